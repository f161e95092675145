// rapid devices: the comedi boards present (/dev/comedi*), their driver and board names, and
// whether each fits a channel map.

#include <QCommandLineParser>

#include <cstdio>
#include <optional>
#include <string>

#include "app/cli.h"
#include "app/data_dir.h"
#include "daq/channel_map.h"
#include "daq/comedi.h"

namespace rapid::app {

int runDevices(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(
      "List the comedi devices (/dev/comedi*) with their driver and board names; with\n"
      "--channel-map, say whether each fits it (subdevice types, channels, ranges) and how a\n"
      "100 Hz run would be paced: 'command' (the board's own sample clock, a comedi command\n"
      "tested but not started) or 'software' (clock_nanosleep; the reason is given). A map that\n"
      "asks for \"pacing\": \"command\" does not fit a board that cannot run one.\n\n"
      "  rapid devices [--channel-map ni-pci-6221]\n\n"
      "--channel-map is a channel map file or the name of one in <data>/channel-maps/ (<data>:\n"
      "$RAPID_DATA_DIR, else <prefix>/share/rapid beside <prefix>/bin/rapid).");
  parser.addHelpOption();
  const QCommandLineOption map_opt("channel-map", "channel map to check the boards against",
                                   "FILE|NAME");
  const QCommandLineOption dev_dir_opt("dev-dir", "directory to scan (default /dev)", "DIR",
                                       "/dev");
  parser.addOptions({map_opt, dev_dir_opt});
  if (const auto done = parseArguments(parser, args, "devices")) return *done;
  if (!parser.positionalArguments().isEmpty()) {
    std::fprintf(stderr, "rapid devices: unexpected argument '%s'\n",
                 qPrintable(parser.positionalArguments().first()));
    return kExitUsage;
  }
  std::optional<daq::ChannelMap> map;
  if (parser.isSet(map_opt)) {
    try {
      const std::string name = parser.value(map_opt).toStdString();
      map = daq::readChannelMap(findDataFile(name, "channel-maps").value_or(name));
    } catch (const daq::ChannelMapError& e) {
      std::fprintf(stderr, "rapid devices: %s\n", e.what());
      return kExitInvalidInput;
    }
  }
  const std::string dev_dir = parser.value(dev_dir_opt).toStdString();
  std::vector<daq::ComediDeviceInfo> devices;
  try {
    devices = daq::findComediDevices(map, dev_dir);
  } catch (const daq::DeviceError& e) {
    std::fprintf(stderr, "rapid devices: %s\n", e.what());
    return kExitDevice;
  }
  if (devices.empty()) {
    std::printf(
        "no comedi devices found (%s/comedi*): is a board plugged in and its driver\n"
        "loaded (modprobe <driver>; comedi_config for ISA boards)? The sim backend needs\n"
        "none: rapid run --backend sim ...\n",
        dev_dir.c_str());
    return kExitOk;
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
  return kExitOk;
}

}  // namespace rapid::app
