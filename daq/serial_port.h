#pragma once
// A serial port in raw mode (termios): the USB bench's /dev/ttyACM0 or /dev/ttyUSB0 (the
// Arduino's USB-serial bridge), or a pty for the simulator. Owned by RAII; every failure is a
// DeviceError naming the port. Qt-free.
//
// The port is opened non-blocking and exclusively (flock and TIOCEXCL: a second rapid cannot
// talk to the same bench); waits are poll() with a timeout. A device that disappears (USB
// unplugged, the pty's other side closed) reads as a hang-up or EIO and is reported as such.
// Opening asserts DTR, which resets an Arduino (its bootloader then runs for 1-2 s); HUPCL is
// cleared so that closing does not drop DTR and the next open does not reset the board again.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include "daq/backend.h"

namespace rapid::daq {

class SerialPort {
 public:
  /// 8N1, no flow control, raw. @throws DeviceError (no such device, busy, baud not supported).
  SerialPort(std::string path, int baud);
  ~SerialPort();
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  /// Writes every byte, waiting up to `timeout_s` in all for the port to take them.
  /// @throws DeviceError (gone, timed out).
  void write(std::span<const std::uint8_t> bytes, double timeout_s = 0.5);
  /// Waits up to `timeout_s` for bytes, then returns what is there (0 = nothing came).
  /// @throws DeviceError if the device has gone away.
  std::size_t read(std::span<std::uint8_t> buffer, double timeout_s);
  /// Drops whatever was received and not read yet.
  void discardInput();

  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  [[noreturn]] void fail(const std::string& what, int err) const;
  std::string path_;
  int fd_ = -1;
};

}  // namespace rapid::daq
