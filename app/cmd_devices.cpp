// rapid devices: the comedi boards present (/dev/comedi*), their driver and board names, and
// whether each fits a channel map.

#include <QCommandLineParser>

#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "app/cli.h"
#include "app/cli_json.h"
#include "daq/backend_comedi.h"
#include "daq/channel_map.h"

namespace rapid::app {

namespace {

constexpr const char* kDevicesDescription =
    "List the comedi devices (/dev/comedi*) with their driver and board names; with\n"
    "--channel-map, say whether each fits it (subdevice types, channels, ranges) and how a\n"
    "100 Hz run would be paced: 'command' (the board's own sample clock, a comedi command\n"
    "tested but not started) or 'software' (clock_nanosleep; the reason is given). A map that\n"
    "asks for \"pacing\": \"command\" does not fit a board that cannot run one.\n\n"
    "  rapid devices [--channel-map electrical/channel-maps/ni-pci-6221.json]\n\n"
    "--json prints one object (schema rapid-devices, docs/cli-json.md).";

struct DevicesOptions {
  std::string channel_map;  ///< empty: list only
  std::string dev_dir = "/dev";
  bool json = false;
};

/// nullopt after --help. @throws UsageError.
std::optional<DevicesOptions> parseDevices(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(kDevicesDescription);
  parser.addHelpOption();
  const QCommandLineOption map_opt("channel-map", "channel map to check the boards against",
                                   "FILE");
  const QCommandLineOption dev_dir_opt("dev-dir", "directory to scan (default /dev)", "DIR",
                                       "/dev");
  const QCommandLineOption json_opt("json", "print JSON");
  parser.addOptions({map_opt, dev_dir_opt, json_opt});
  if (!parseOrHelp(parser, args, "devices")) return std::nullopt;
  requireNoPositional(parser);
  return DevicesOptions{textValue(parser, map_opt), textValue(parser, dev_dir_opt),
                        parser.isSet(json_opt)};
}

Json devicesJson(const DevicesOptions& o, const std::optional<daq::ChannelMap>& map,
                 const std::vector<daq::ComediDeviceInfo>& devices) {
  Json doc = jsonDocument("devices");
  doc["dev_dir"] = o.dev_dir;
  doc["channel_map"] = map ? Json(map->source) : Json(nullptr);
  Json list = Json::array();
  for (const auto& d : devices) {
    const bool opened = d.open_error.empty();
    Json e;
    e["path"] = d.path.string();
    e["open_error"] = opened ? Json(nullptr) : Json(d.open_error);
    e["driver"] = opened ? Json(d.driver) : Json(nullptr);
    e["board"] = opened ? Json(d.board) : Json(nullptr);
    e["subdevices"] = opened ? Json(d.subdevices) : Json(nullptr);
    e["fits"] = map && opened ? Json(d.problems.empty()) : Json(nullptr);
    e["problems"] = d.problems;
    e["pacing"] = map && opened && d.problems.empty() ? Json(d.pacing) : Json(nullptr);
    list.push_back(e);
  }
  doc["devices"] = list;
  return doc;
}

void listDevices(const DevicesOptions& o) {
  std::optional<daq::ChannelMap> map;
  if (!o.channel_map.empty()) map = daq::readChannelMap(o.channel_map);
  std::vector<daq::ComediDeviceInfo> devices;
  try {
    devices = daq::listComediDevices(daq::realComediApi(), map, o.dev_dir);
  } catch (const daq::DeviceError& e) {
    throw DeviceFault(e.what());
  }
  if (o.json) return printJson(devicesJson(o, map, devices));
  if (devices.empty()) {
    std::printf(
        "no comedi devices found (%s/comedi*): is a board plugged in and its driver\n"
        "loaded (modprobe <driver>; comedi_config for ISA boards)? The sim backend needs\n"
        "none: rapid run --backend sim ...\n",
        o.dev_dir.c_str());
    return;
  }
  bool any_fit = false;
  for (const auto& d : devices) {
    if (!d.open_error.empty()) {
      std::printf("%s: cannot open: %s\n", d.path.c_str(), d.open_error.c_str());
      continue;
    }
    std::printf("%s: driver %s, board %s, %d subdevices", d.path.c_str(), d.driver.c_str(),
                d.board.c_str(), d.subdevices);
    if (!map) {
      std::printf("\n");
    } else if (d.problems.empty()) {
      any_fit = true;
      std::printf(": fits %s\n    pacing: %s\n", map->source.c_str(), d.pacing.c_str());
    } else {
      std::printf(": does NOT fit %s:\n", map->source.c_str());
      for (const auto& p : d.problems) std::printf("    %s\n", p.c_str());
    }
  }
  if (map && !any_fit) std::printf("no device fits the channel map %s\n", map->source.c_str());
}

}  // namespace

void runDevices(const QStringList& args) {
  if (const auto options = parseDevices(args)) listDevices(*options);
}

}  // namespace rapid::app
