// rapid devices: the comedi boards present (/dev/comedi*), their driver and board names, and
// whether each fits a channel map; then the USB serial devices and what each answers to the USB
// bench's HELLO.

#include <QCommandLineParser>

#include <cstdio>
#include <optional>
#include <string>

#include "app/cli.h"
#include "app/data_dir.h"
#include "daq/backend_usb.h"
#include "daq/channel_map.h"
#include "daq/comedi.h"

namespace rapid::app {

namespace {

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

}  // namespace

int runDevices(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(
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
      "$RAPID_DATA_DIR, else <prefix>/share/rapid beside <prefix>/bin/rapid).");
  parser.addHelpOption();
  const QCommandLineOption map_opt("channel-map", "channel map to check the boards against",
                                   "FILE|NAME");
  const QCommandLineOption dev_dir_opt("dev-dir", "directory to scan (default /dev)", "DIR",
                                       "/dev");
  const QCommandLineOption usb_timeout_opt(
      "usb-timeout", "seconds to wait for each USB device's answer (default 3)", "S", "3");
  parser.addOptions({map_opt, dev_dir_opt, usb_timeout_opt});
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
  bool timeout_ok = false;
  const double usb_timeout_s = parser.value(usb_timeout_opt).toDouble(&timeout_ok);
  if (!timeout_ok || !(usb_timeout_s > 0.0) || usb_timeout_s > 60.0) {
    std::fprintf(stderr, "rapid devices: --usb-timeout '%s': expected seconds in (0, 60]\n",
                 qPrintable(parser.value(usb_timeout_opt)));
    return kExitUsage;
  }
  if (!daq::comediBuilt()) {
    // The USB benches need no libcomedi: a build without it still lists them.
    std::printf(
        "comedi boards: not checked, this rapid was built without libcomedi "
        "(-DRAPID_WITH_COMEDI=OFF)\n");
  } else {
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
    if (map && !devices.empty() && !any_fit) {
      std::printf("no device fits the channel map %s\n", map->source.c_str());
    }
  }
  printUsbDevices(daq::listUsbDevices(dev_dir, usb_timeout_s), dev_dir);
  return kExitOk;
}

}  // namespace rapid::app
