#include "daq/serial_port.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "base/numeric.h"

namespace rapid::daq {

namespace {

speed_t speedFor(int baud) {
  switch (baud) {
    case 9600:
      return B9600;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    case 230400:
      return B230400;
    case 500000:
      return B500000;
    case 1000000:
      return B1000000;
    default:
      return B0;
  }
}

int pollMs(double seconds) {
  return seconds <= 0.0 ? 0 : static_cast<int>(std::ceil(seconds * 1e3));
}

bool gone(int err) {
  return err == EIO || err == ENXIO || err == ENODEV || err == EBADF;
}

}  // namespace

void SerialPort::fail(const std::string& what, int err) const {
  throw DeviceError(path_ + ": " + what + ": " + std::strerror(err));
}

SerialPort::SerialPort(std::string path, int baud) : path_(std::move(path)) {
  const speed_t speed = speedFor(baud);
  if (speed == B0) {
    throw DeviceError(path_ + ": baud rate " + std::to_string(baud) + " not supported");
  }
  fd_ = ::open(path_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    const int err = errno;
    if (err == EACCES) {
      throw DeviceError(path_ + ": cannot open: " + std::strerror(err) +
                        " (add yourself to the 'dialout' group, then log in again)");
    }
    fail("cannot open", err);
  }
  try {
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      if (err == EWOULDBLOCK) throw DeviceError(path_ + ": in use by another process");
      fail("flock", err);
    }
    ::ioctl(fd_, TIOCEXCL);  // best effort: a pty may refuse it
    termios t{};
    if (tcgetattr(fd_, &t) != 0) fail("not a serial port (tcgetattr)", errno);
    cfmakeraw(&t);
    t.c_cflag |= CLOCAL | CREAD;
    t.c_cflag &= ~(CSTOPB | PARENB | CRTSCTS | HUPCL);
    t.c_cc[VMIN] = 0;
    t.c_cc[VTIME] = 0;
    if (cfsetispeed(&t, speed) != 0 || cfsetospeed(&t, speed) != 0) fail("cfsetspeed", errno);
    if (tcsetattr(fd_, TCSANOW, &t) != 0) fail("tcsetattr", errno);
  } catch (...) {
    ::close(fd_);
    fd_ = -1;
    throw;
  }
}

SerialPort::~SerialPort() {
  if (fd_ < 0) return;
  // The exclusive flag belongs to the tty, not to this descriptor: clear it, or a tty kept open
  // elsewhere (the simulator holds its pty) would refuse the next open.
  ::ioctl(fd_, TIOCNXCL);
  ::close(fd_);
}

void SerialPort::write(std::span<const std::uint8_t> bytes, double timeout_s) {
  const double give_up = base::monotonicS() + timeout_s;
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    const int err = errno;
    if (n < 0 && err != EAGAIN && err != EINTR) {
      if (gone(err)) fail("the device has gone away (write)", err);
      fail("write", err);
    }
    const double left = give_up - base::monotonicS();
    if (left <= 0.0) {
      throw DeviceError(path_ + ": the port took no data for " + std::to_string(timeout_s) +
                        " s (write)");
    }
    pollfd p{fd_, POLLOUT, 0};
    if (::poll(&p, 1, pollMs(left)) > 0 && (p.revents & (POLLHUP | POLLERR)) != 0) {
      throw DeviceError(path_ + ": the device has gone away (hang-up while writing)");
    }
  }
}

std::size_t SerialPort::read(std::span<std::uint8_t> buffer, double timeout_s) {
  const double give_up = base::monotonicS() + timeout_s;
  for (;;) {
    pollfd p{fd_, POLLIN, 0};
    const int rc = ::poll(&p, 1, pollMs(give_up - base::monotonicS()));
    if (rc < 0) {
      if (errno == EINTR) return 0;  // a signal: the caller polls its stop flag
      fail("poll", errno);
    }
    if (rc == 0) return 0;
    if ((p.revents & POLLIN) != 0) {
      const ssize_t n = ::read(fd_, buffer.data(), buffer.size());
      if (n > 0) return static_cast<std::size_t>(n);
      const int err = errno;
      if (n == 0) throw DeviceError(path_ + ": the device has gone away (end of file)");
      if (err == EAGAIN || err == EINTR) continue;
      if (gone(err)) fail("the device has gone away (read)", err);
      fail("read", err);
    }
    if ((p.revents & (POLLHUP | POLLERR | POLLNVAL)) != 0) {
      throw DeviceError(path_ + ": the device has gone away (hang-up)");
    }
  }
}

void SerialPort::discardInput() {
  tcflush(fd_, TCIFLUSH);
}

}  // namespace rapid::daq
