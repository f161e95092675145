// rapid devices: the comedi boards present (/dev/comedi*), their driver and board names, and
// whether each fits a channel map.

#include <QCommandLineParser>

#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "app/cli.h"
#include "app/cli_json.h"
#include "app/data_dir.h"
#include "daq/backend_usb.h"
#include "daq/channel_map.h"
#include "daq/comedi.h"

namespace rapid::app {

namespace {

constexpr const char* kDevicesDescription =
    "List the comedi devices (/dev/comedi*) with their driver and board names; with\n"
    "--channel-map, say whether each fits it (subdevice types, channels, ranges) and how a\n"
    "100 Hz run would be paced: 'command' (the board's own sample clock, a comedi command\n"
    "tested but not started) or 'software' (clock_nanosleep; the reason is given). A map that\n"
    "asks for \"pacing\": \"command\" does not fit a board that cannot run one.\n"
    "Then the USB serial devices (/dev/ttyACM*, /dev/ttyUSB*): each is opened (which resets an\n"
    "Arduino) and asked HELLO; a USB bench answers with its firmware, protocol version and\n"
    "board, and is 'ready' if this rapid speaks its protocol.\n\n"
    "  rapid devices [--channel-map ni-pci-6221]\n\n"
    "--channel-map is a channel map file or the name of one in <data>/channel-maps/ (<data>:\n"
    "$RAPID_DATA_DIR, else <prefix>/share/rapid beside <prefix>/bin/rapid).\n"
    "--json prints one object (schema rapid-devices, docs/cli-json.md).";

struct DevicesOptions {
  std::string channel_map;  ///< empty: list only
  std::string dev_dir = "/dev";
  double usb_timeout_s = 3.0;  ///< how long each USB device has to answer HELLO
  bool json = false;
};

/// nullopt after --help. @throws UsageError.
std::optional<DevicesOptions> parseDevices(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(kDevicesDescription);
  parser.addHelpOption();
  const QCommandLineOption map_opt("channel-map", "channel map to check the boards against",
                                   "FILE|NAME");
  const QCommandLineOption dev_dir_opt("dev-dir", "directory to scan (default /dev)", "DIR",
                                       "/dev");
  const QCommandLineOption usb_timeout_opt(
      "usb-timeout", "seconds to wait for each USB device's answer (default 3)", "S");
  const QCommandLineOption json_opt("json", "print JSON");
  parser.addOptions({map_opt, dev_dir_opt, usb_timeout_opt, json_opt});
  if (!parseOrHelp(parser, args, "devices")) return std::nullopt;
  requireNoPositional(parser);
  DevicesOptions o;
  o.channel_map = textValue(parser, map_opt);
  o.dev_dir = textValue(parser, dev_dir_opt);
  if (parser.isSet(usb_timeout_opt)) {
    o.usb_timeout_s = numberValue(parser, usb_timeout_opt, base::Range::leftOpen(0.0, 60.0));
  }
  o.json = parser.isSet(json_opt);
  return o;
}

Json usbDevicesJson(const std::vector<daq::UsbDeviceInfo>& found) {
  Json list = Json::array();
  for (const auto& d : found) {
    Json e;
    e["path"] = d.path.string();
    e["error"] = d.info ? Json(nullptr) : Json(d.error);
    if (d.info) {
      const daq::usb::Info& i = *d.info;
      e["firmware"] = i.firmwareVersion();
      e["protocol"] = i.protocol;
      e["mcu"] = i.mcuName();
      e["board_id"] = i.board_id == 0xFFFF ? Json(nullptr) : Json(i.board_id);
      e["tick_clock_hz"] = i.tick_clock_hz;
      e["duty_steps"] = static_cast<unsigned>(i.pwm_top) + 1U;
    }
    e["compatible"] = d.info && d.compatible;
    list.push_back(e);
  }
  return list;
}

Json devicesJson(const DevicesOptions& o, const std::optional<daq::ChannelMap>& map,
                 bool comedi_checked, const std::vector<daq::ComediDeviceInfo>& devices,
                 const std::vector<daq::UsbDeviceInfo>& usb_devices) {
  Json doc = jsonDocument("devices");
  doc["dev_dir"] = o.dev_dir;
  doc["channel_map"] = map ? Json(map->source) : Json(nullptr);
  // false in a build without libcomedi: "devices" is then empty because nothing was looked at.
  doc["comedi_checked"] = comedi_checked;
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
  doc["usb_devices"] = usbDevicesJson(usb_devices);
  return doc;
}

void printComediDevices(const DevicesOptions& o, const std::optional<daq::ChannelMap>& map,
                        const std::vector<daq::ComediDeviceInfo>& devices) {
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

void printUsbDevices(const std::vector<daq::UsbDeviceInfo>& found, const std::string& dev_dir) {
  if (found.empty()) {
    std::printf("no USB serial devices found (%s/ttyACM*, %s/ttyUSB*)\n", dev_dir.c_str(),
                dev_dir.c_str());
    return;
  }
  for (const auto& d : found) {
    if (!d.info) {
      std::printf("%s: %s\n", d.path.c_str(), d.error.c_str());
      continue;
    }
    const daq::usb::Info& i = *d.info;
    const std::string board = i.board_id == 0xFFFF ? std::string("board id unset")
                                                   : "board id " + std::to_string(i.board_id);
    std::printf("%s: rapid USB bench, firmware %s (protocol %d), %s, %s", d.path.c_str(),
                i.firmwareVersion().c_str(), i.protocol, i.mcuName().c_str(), board.c_str());
    if (d.compatible) {
      std::printf(", tick clock %u Hz, %u duty steps: ready\n",
                  static_cast<unsigned>(i.tick_clock_hz), static_cast<unsigned>(i.pwm_top + 1U));
    } else {
      std::printf(
          ": NOT usable, this rapid speaks protocol %d: flash the firmware that comes "
          "with it (electrical/firmware: make flash)\n",
          daq::usb::protocolVersion());
    }
  }
}

void listDevices(const DevicesOptions& o) {
  std::optional<daq::ChannelMap> map;
  if (!o.channel_map.empty()) {
    map = daq::readChannelMap(findDataFile(o.channel_map, "channel-maps").value_or(o.channel_map));
  }
  std::vector<daq::ComediDeviceInfo> devices;
  // The USB benches need no libcomedi: a build without it still lists them.
  const bool comedi_checked = daq::comediBuilt();
  if (comedi_checked) {
    try {
      devices = daq::findComediDevices(map, o.dev_dir);
    } catch (const daq::DeviceError& e) {
      throw DeviceFault(e.what());
    }
  }
  const std::vector<daq::UsbDeviceInfo> usb_devices =
      daq::listUsbDevices(o.dev_dir, o.usb_timeout_s);
  if (o.json) return printJson(devicesJson(o, map, comedi_checked, devices, usb_devices));
  if (comedi_checked) {
    printComediDevices(o, map, devices);
  } else {
    std::printf(
        "comedi boards: not checked, this rapid was built without libcomedi "
        "(-DRAPID_WITH_COMEDI=OFF)\n");
  }
  printUsbDevices(usb_devices, o.dev_dir);
}

}  // namespace

void runDevices(const QStringList& args) {
  if (const auto options = parseDevices(args)) listDevices(*options);
}

}  // namespace rapid::app
