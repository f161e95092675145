#include "store/wal_append_vfs.h"

#include <sqlite3.h>

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstring>
#include <mutex>
#include <new>
#include <stdexcept>
#include <vector>

namespace rapid::store {

namespace {

// The most the default VFS writes in one call: its unixWrite passes a length of at most
// 0x1ffff bytes to pwrite (os_unix.c, seekAndWriteFd: "nBuf &= 0x1ffff"), SQLite's own writes
// being a page at most (64 KiB). Fifteen frames of 8 KiB pages, seven of 16 KiB.
constexpr std::size_t kBufferBytes = 0x1ffff;
constexpr int kFrameHeaderBytes = 24;  // a WAL frame's header (sqlite's wal.c, "WAL FORMAT")
constexpr int kWalHeaderBytes = 32;    // the log's own header, at offset 0

std::atomic<std::uint64_t> requested_writes{0};
std::atomic<std::uint64_t> system_writes{0};

sqlite3_vfs* real_vfs = nullptr;  // the default VFS, wrapped
sqlite3_vfs wal_append_vfs{};

/// A WAL file: SQLite's handle, the default VFS's file it wraps (placed right after it, in the
/// memory SQLite allocates: szOsFile), and the frames not yet passed on.
struct WalFile {
  sqlite3_file base;
  sqlite3_file* real;
  std::vector<unsigned char>* pending;  ///< bytes for offsets [start, start + size)
  sqlite3_int64 start;
  sqlite3_int64 written_end;  ///< past the last run passed on (and any write made through)
  std::size_t page_bytes;     ///< the size of the last page written (0: none yet)
  bool commit_frame_open;     ///< the last write was a commit frame's header: flush after its page
};

constexpr std::size_t kRealOffset = (sizeof(WalFile) + 15) / 16 * 16;

WalFile& self(sqlite3_file* f) {
  return *reinterpret_cast<WalFile*>(f);
}
const sqlite3_io_methods& real(const WalFile& w) {
  return *w.real->pMethods;
}

/// Passes the buffered frames on in one write. On failure they are dropped: the transaction
/// they belong to fails with the error, and SQLite never reads frames past its last commit.
int flush(WalFile& w) {
  w.commit_frame_open = false;
  if (w.pending->empty()) return SQLITE_OK;
  const auto size = static_cast<int>(w.pending->size());
  system_writes.fetch_add(1, std::memory_order_relaxed);
  const int rc = real(w).xWrite(w.real, w.pending->data(), size, w.start);
  // The run's end, even below an earlier one: after the log restarted, its frames are the
  // file's new content.
  w.written_end = w.start + size;
  w.pending->clear();
  return rc;
}

int walClose(sqlite3_file* f) {
  WalFile& w = self(f);
  const int flushed = flush(w);
  const int closed = real(w).xClose(w.real);
  delete w.pending;
  w.pending = nullptr;
  return flushed != SQLITE_OK ? flushed : closed;
}

bool isCommitFrameHeader(const void* data, int amount) {
  if (amount != kFrameHeaderBytes) return false;
  const auto* b = static_cast<const unsigned char*>(data);
  return (b[4] | b[5] | b[6] | b[7]) != 0;  // "for commit records, the size of the database"
}

int walWrite(sqlite3_file* f, const void* data, int amount, sqlite3_int64 offset) {
  WalFile& w = self(f);
  requested_writes.fetch_add(1, std::memory_order_relaxed);
  const auto bytes = static_cast<std::size_t>(amount);
  // A frame's header is buffered only with room for its page after it (the last page size
  // seen), so that a full buffer goes out in whole frames.
  const std::size_t room = bytes + (amount == kFrameHeaderBytes ? w.page_bytes : 0);
  const bool appends = !w.pending->empty() &&
                       offset == w.start + static_cast<sqlite3_int64>(w.pending->size()) &&
                       w.pending->size() + room <= kBufferBytes;
  if (amount > kWalHeaderBytes) w.page_bytes = bytes;
  if (!appends) {
    if (const int rc = flush(w); rc != SQLITE_OK) return rc;
    // A new run starts only with a frame's header written past everything already passed on,
    // or with the log's header when the log restarts from its beginning. Anything else is
    // SQLite rewriting a frame or a checksum in place (or a page too large to buffer): written
    // through at once, in order.
    const bool starts_run = (amount == kFrameHeaderBytes && offset >= w.written_end) ||
                            (amount == kWalHeaderBytes && offset == 0);
    if (!starts_run) {
      system_writes.fetch_add(1, std::memory_order_relaxed);
      w.written_end = std::max(w.written_end, offset + amount);
      return real(w).xWrite(w.real, data, amount, offset);
    }
    w.start = offset;
  }
  const auto* p = static_cast<const unsigned char*>(data);
  w.pending->insert(w.pending->end(), p, p + amount);
  if (w.commit_frame_open) return flush(w);  // the commit frame's page: the transaction is whole
  w.commit_frame_open = isCommitFrameHeader(data, amount);
  return SQLITE_OK;
}

int walTruncate(sqlite3_file* f, sqlite3_int64 size) {
  WalFile& w = self(f);
  if (const int rc = flush(w); rc != SQLITE_OK) return rc;
  w.written_end = std::min(w.written_end, size);
  return real(w).xTruncate(w.real, size);
}

/// The default VFS's `Method` on the log, once the buffered frames are passed on: every method
/// but the writes, the close, the truncation and the two that only describe the device.
template <auto Method, typename... Args>
int afterFlush(sqlite3_file* f, Args... args) {
  WalFile& w = self(f);
  if (const int rc = flush(w); rc != SQLITE_OK) return rc;
  return (real(w).*Method)(w.real, args...);
}

int walSectorSize(sqlite3_file* f) {
  return real(self(f)).xSectorSize(self(f).real);
}

int walDeviceCharacteristics(sqlite3_file* f) {
  return real(self(f)).xDeviceCharacteristics(self(f).real);
}

// A log file has no shared memory and no memory map of its own (SQLite asks those of the
// database file), so its methods stop at version 1.
constexpr sqlite3_io_methods kWalMethods = {
    1,
    walClose,
    afterFlush<&sqlite3_io_methods::xRead, void*, int, sqlite3_int64>,
    walWrite,
    walTruncate,
    afterFlush<&sqlite3_io_methods::xSync, int>,
    afterFlush<&sqlite3_io_methods::xFileSize, sqlite3_int64*>,
    afterFlush<&sqlite3_io_methods::xLock, int>,
    afterFlush<&sqlite3_io_methods::xUnlock, int>,
    afterFlush<&sqlite3_io_methods::xCheckReservedLock, int*>,
    afterFlush<&sqlite3_io_methods::xFileControl, int, void*>,
    walSectorSize,
    walDeviceCharacteristics,
    nullptr,
    nullptr,
    nullptr,
    nullptr,
    nullptr,
    nullptr};

int walAppendOpen(sqlite3_vfs* /*vfs*/, sqlite3_filename name, sqlite3_file* file, int flags,
                  int* out_flags) {
  if ((flags & SQLITE_OPEN_WAL) == 0) {
    // Everything but a log is the default VFS's own file, in the same memory: no indirection.
    return real_vfs->xOpen(real_vfs, name, file, flags, out_flags);
  }
  // The handle begins its life here, in the memory SQLite allocated for it (szOsFile bytes).
  auto& w = *new (file) WalFile{};
  w.base.pMethods = nullptr;  // until the whole handle is ready: SQLite then never closes it
  w.real = reinterpret_cast<sqlite3_file*>(reinterpret_cast<char*>(file) + kRealOffset);
  w.real->pMethods = nullptr;
  const int rc = real_vfs->xOpen(real_vfs, name, w.real, flags, out_flags);
  if (rc != SQLITE_OK) {
    if (w.real->pMethods != nullptr) w.real->pMethods->xClose(w.real);
    return rc;
  }
  w.pending = new (std::nothrow) std::vector<unsigned char>();
  if (w.pending == nullptr) {
    w.real->pMethods->xClose(w.real);
    return SQLITE_NOMEM;
  }
  w.pending->reserve(kBufferBytes);
  w.start = 0;
  w.written_end = 0;
  w.page_bytes = 0;
  w.commit_frame_open = false;
  w.base.pMethods = &kWalMethods;
  return SQLITE_OK;
}

std::once_flag registered;

}  // namespace

const char* walAppendVfsName() {
  std::call_once(registered, [] {
    real_vfs = sqlite3_vfs_find(nullptr);
    if (real_vfs == nullptr) return;
    wal_append_vfs = *real_vfs;  // every other method, and its pAppData, as the default's
    wal_append_vfs.zName = "rapid-wal-append";
    wal_append_vfs.szOsFile = static_cast<int>(kRealOffset) + real_vfs->szOsFile;
    wal_append_vfs.xOpen = walAppendOpen;
    wal_append_vfs.pNext = nullptr;
    if (sqlite3_vfs_register(&wal_append_vfs, 0) != SQLITE_OK) real_vfs = nullptr;
  });
  if (real_vfs == nullptr) throw std::runtime_error("SQLite has no default VFS to write the WAL");
  return wal_append_vfs.zName;
}

WalAppendCounts walAppendCounts() {
  return {requested_writes.load(std::memory_order_relaxed),
          system_writes.load(std::memory_order_relaxed)};
}

}  // namespace rapid::store
