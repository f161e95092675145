#include "base/file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <bit>
#include <cstdio>
#include <cstring>
#include <tuple>
#include <utility>

namespace rapid::base {

namespace {

constexpr mode_t kNewFileMode = 0666;  // the umask narrows it, as for any program's output

/// Throws FileError for the current errno, read before anything else can change it.
[[noreturn]] void failWithErrno(const std::filesystem::path& path, const char* action) {
  const int err = errno;
  throw FileError(path, action, err);
}

class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  [[nodiscard]] int get() const { return fd_; }
  [[nodiscard]] int release() { return std::exchange(fd_, -1); }

 private:
  int fd_ = -1;
};

void writeAll(int fd, std::string_view bytes, const std::filesystem::path& path) {
  while (!bytes.empty()) {
    const ssize_t n = ::write(fd, bytes.data(), bytes.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      failWithErrno(path, "write");
    }
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
}

void syncDirectoryOf(const std::filesystem::path& path) {
  std::filesystem::path dir = path.parent_path();
  if (dir.empty()) dir = ".";
  const Fd fd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (fd.get() < 0) failWithErrno(dir, "open the directory");
  // EINVAL: a file system that cannot sync directories; the rename is all it offers.
  if (::fsync(fd.get()) != 0 && errno != EINVAL) failWithErrno(dir, "sync the directory");
}

/// "<name>.tmp.<pid>.<n>" beside `path`, created with O_EXCL so that two writers of one target
/// never share a temporary file.
Fd createTemporaryBeside(const std::filesystem::path& path, std::filesystem::path& tmp) {
  static std::atomic<unsigned> counter{0};
  for (int attempt = 0;; ++attempt) {
    tmp = path;
    tmp += ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, kNewFileMode);
    if (fd >= 0) return Fd(fd);
    if (errno != EEXIST || attempt == 100) failWithErrno(tmp, "create");
  }
}

}  // namespace

FileError::FileError(std::filesystem::path path, std::string action, int os_errno)
    : std::runtime_error(path.string() + ": cannot " + action + ": " + std::strerror(os_errno)),
      path_(std::move(path)),
      reason_("cannot " + action + ": " + std::strerror(os_errno)),
      errno_(os_errno) {}

namespace {

/// The read loop of both readers: sized from fstat and read with read(2).
/// `reserve(n, kept)` makes room for at least n bytes, keeping the first `kept`, and returns the
/// storage and its size. Returns the file's size.
template <class Reserve>
std::size_t readWhole(const std::filesystem::path& path, Reserve&& reserve) {
  const Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) failWithErrno(path, "open for reading");
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) failWithErrno(path, "stat");
  if (S_ISDIR(st.st_mode)) throw FileError(path, "read", EISDIR);
  const std::size_t expected = st.st_size > 0 ? static_cast<std::size_t>(st.st_size) : 0;
  // One spare byte: reaching it means the file grew while read.
  auto [data, room] = reserve(expected + 1, std::size_t{0});
  std::size_t size = 0;
  for (;;) {
    if (size == room) std::tie(data, room) = reserve(2 * room + 4096, size);
    const ssize_t n = ::read(fd.get(), data + size, room - size);
    if (n == 0) break;
    if (n < 0) {
      if (errno == EINTR) continue;
      failWithErrno(path, "read");
    }
    size += static_cast<std::size_t>(n);
  }
  return size;
}

}  // namespace

void readFile(const std::filesystem::path& path, std::string& bytes) {
  const std::size_t size = readWhole(path, [&](std::size_t n, std::size_t) {
    bytes.resize(n);
    return std::pair{bytes.data(), bytes.size()};
  });
  bytes.resize(size);
}

std::string_view FileReadBuffer::read(const std::filesystem::path& path) {
  size_ = 0;
  size_ = readWhole(path, [&](std::size_t n, std::size_t kept) {
    if (n > capacity_) {
      const std::size_t capacity = std::bit_ceil(n);
      auto grown = std::make_unique_for_overwrite<char[]>(capacity);
      if (kept > 0) std::memcpy(grown.get(), data_.get(), kept);
      data_ = std::move(grown);
      capacity_ = capacity;
    }
    return std::pair{data_.get(), capacity_};
  });
  return bytes();
}

void prefetchFile(const std::filesystem::path& path) noexcept {
  // O_NONBLOCK: a FIFO named on the command line must not stall the caller here.
  const Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK));
  if (fd.get() < 0) return;
  // Length 0: to the end of the file. The readahead is queued, not waited for; the result is
  // ignored because a failed hint only means the reader waits as it would have anyway.
  (void)::posix_fadvise(fd.get(), 0, 0, POSIX_FADV_WILLNEED);
}

std::string readFile(const std::filesystem::path& path) {
  std::string bytes;
  readFile(path, bytes);
  return bytes;
}

void renameDurably(const std::filesystem::path& from, const std::filesystem::path& to) {
  if (std::rename(from.c_str(), to.c_str()) != 0) {
    const int err = errno;
    throw FileError(from, "rename to " + to.string(), err);
  }
  syncDirectoryOf(to);
}

void writeFileAtomically(const std::filesystem::path& path, std::string_view bytes) {
  std::filesystem::path tmp;
  Fd fd = createTemporaryBeside(path, tmp);
  try {
    writeAll(fd.get(), bytes, tmp);
    if (::fsync(fd.get()) != 0) failWithErrno(tmp, "sync");
    if (::close(fd.release()) != 0) failWithErrno(tmp, "close");
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
      const int err = errno;
      throw FileError(path, "replace (rename from " + tmp.filename().string() + ")", err);
    }
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
  syncDirectoryOf(path);
}

OutputFile::OutputFile(std::filesystem::path path) : path_(std::move(path)) {
  fd_ = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, kNewFileMode);
  if (fd_ < 0) failWithErrno(path_, "open for writing");
}

OutputFile::~OutputFile() {
  if (fd_ >= 0) ::close(fd_);
}

OutputFile::OutputFile(OutputFile&& other) noexcept
    : path_(std::move(other.path_)), fd_(std::exchange(other.fd_, -1)) {}

OutputFile& OutputFile::operator=(OutputFile&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    path_ = std::move(other.path_);
    fd_ = std::exchange(other.fd_, -1);
  }
  return *this;
}

void OutputFile::write(std::string_view bytes) {
  if (fd_ < 0) throw FileError(path_, "write", EBADF);
  writeAll(fd_, bytes, path_);
}

void OutputFile::sync() {
  if (fd_ < 0) throw FileError(path_, "sync", EBADF);
  if (::fsync(fd_) != 0) failWithErrno(path_, "sync");
}

void OutputFile::close() {
  if (fd_ < 0) return;
  if (::close(std::exchange(fd_, -1)) != 0) failWithErrno(path_, "close");
}

}  // namespace rapid::base
