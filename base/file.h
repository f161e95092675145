#pragma once
// Files: read one whole, or replace one so that no reader and no crash ever sees half of it.
// POSIX (open/write/fsync/rename): iostreams cannot fsync, and QSaveFile is Qt.

#include <cerrno>
#include <cstddef>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>

namespace rapid::base {

/// An operating-system error on a file. what() is "<path>: cannot <action>: <OS error>", e.g.
/// "out/t.csv.tmp.41.1: cannot write: No space left on device".
class FileError : public std::runtime_error {
 public:
  FileError(std::filesystem::path path, std::string action, int os_errno);
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }
  /// "cannot write: No space left on device": what() without the path.
  [[nodiscard]] const std::string& reason() const { return reason_; }
  [[nodiscard]] int osErrno() const { return errno_; }

 private:
  std::filesystem::path path_;
  std::string reason_;
  int errno_;
};

/// The whole file. @throws FileError.
[[nodiscard]] std::string readFile(const std::filesystem::path& path);
/// The same into `bytes` (resized to the file; its capacity is reused, so a loop over many
/// files allocates once). Sized from fstat and read with read(2): a stream buffer grown
/// geometrically costs more than parsing a trial (docs/benchmarks.md). @throws FileError.
void readFile(const std::filesystem::path& path, std::string& bytes);

/// Asks the kernel to start reading `path` into the page cache (posix_fadvise WILLNEED) and
/// returns without waiting: a reader that gets to the file later then finds it in memory
/// instead of waiting for the disk. Only a hint: a file that cannot be opened is passed over
/// here, and its reader reports it.
void prefetchFile(const std::filesystem::path& path) noexcept;

/// Whole files read one after another into one buffer that grows to powers of two and is never
/// shrunk or zero-filled: unlike a std::string resized to each file, bytes by which a file
/// outgrows the one before are not cleared first (a third of a batch's bytes, and their page
/// faults; docs/benchmarks.md, "Issue 15, fourth pass").
class FileReadBuffer {
 public:
  /// The whole file, valid until the next read(). @throws FileError, as readFile.
  std::string_view read(const std::filesystem::path& path);
  /// What read() returned last.
  [[nodiscard]] std::string_view bytes() const { return {data_.get(), size_}; }

 private:
  std::unique_ptr<char[]> data_;
  std::size_t capacity_ = 0, size_ = 0;
};

/// Replaces `path` with `bytes` atomically and durably: writes a temporary file beside it
/// ("<name>.tmp.<pid>.<n>", created exclusively), fsyncs it, renames it over `path` and fsyncs
/// the directory. Readers see the old file or the new one, never a mix; after a crash the old
/// file or the new one is on disk. The new file gets mode 0666 & ~umask. @throws FileError
/// naming the file and the OS error; the temporary file is removed and `path` is untouched.
void writeFileAtomically(const std::filesystem::path& path, std::string_view bytes);

/// rename(2) `from` over `to`, then fsync of `to`'s directory so the rename survives a crash.
/// @throws FileError.
void renameDurably(const std::filesystem::path& from, const std::filesystem::path& to);

/// A file written in pieces (a trial streamed during a run). Created or truncated on
/// construction (mode 0666 & ~umask). The destructor closes it and keeps what was written.
class OutputFile {
 public:
  /// @throws FileError.
  explicit OutputFile(std::filesystem::path path);
  ~OutputFile();
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;
  OutputFile(OutputFile&& other) noexcept;
  OutputFile& operator=(OutputFile&& other) noexcept;

  /// Writes all of `bytes` (retrying short writes). @throws FileError.
  void write(std::string_view bytes);
  /// fsync(2). @throws FileError.
  void sync();
  /// Closes now, reporting what the destructor would swallow. @throws FileError.
  void close();
  [[nodiscard]] bool isOpen() const { return fd_ >= 0; }
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

}  // namespace rapid::base
