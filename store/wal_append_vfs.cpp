#include "store/wal_append_vfs.h"

#include <sqlite3.h>

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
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
std::atomic<std::uint64_t> copy_reads{0};
std::atomic<std::uint64_t> copy_system_reads{0};
std::atomic<std::uint64_t> copy_writes{0};
std::atomic<std::uint64_t> copy_system_writes{0};

/// The checkpoint copy pass running on this thread, 0 when none: a number of its own for each
/// pass, set by SQLITE_FCNTL_CKPT_START on the database file and cleared by
/// SQLITE_FCNTL_CKPT_DONE (DbFile). SQLite runs a pass on one thread, and between those two
/// calls that thread does nothing but the pass (wal.c, walCheckpoint).
thread_local std::uint64_t t_copy_pass = 0;
std::atomic<std::uint64_t> copy_passes{0};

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
  /// A copy pass's read-ahead (walRead): the log's bytes [ahead_start, ahead_start +
  /// ahead_bytes) in `ahead` (kBufferBytes long), read during pass `ahead_pass`, when the file
  /// was `ahead_limit` bytes long; `ahead_next` is where the page of the frame after the last
  /// one read starts.
  std::vector<unsigned char>* ahead;
  std::size_t ahead_bytes;
  sqlite3_int64 ahead_start;
  sqlite3_int64 ahead_limit;
  sqlite3_int64 ahead_next;
  std::uint64_t ahead_pass;
};

/// A database file: SQLite's handle, the default VFS's file it wraps (right after it, as for
/// WalFile), and a copy pass's pages not yet passed on (dbWrite).
struct DbFile {
  sqlite3_file base;
  sqlite3_file* real;
  std::vector<unsigned char>* pending;  ///< pages for offsets [start, start + size)
  sqlite3_int64 start;
  bool in_pass;            ///< between SQLITE_FCNTL_CKPT_START and SQLITE_FCNTL_CKPT_DONE
  sqlite3_int64 grows_to;  ///< > 0: the pass grows the file to this size, and its writes gather
};

constexpr std::size_t kRealOffset = (std::max(sizeof(WalFile), sizeof(DbFile)) + 15) / 16 * 16;

/// A buffer of `bytes` capacity (and size, if `sized`), or nullptr when memory is short: the VFS
/// runs inside SQLite's C calls, through which no exception may pass.
std::vector<unsigned char>* bufferOf(std::size_t bytes, bool sized) {
  try {
    auto buffer = std::make_unique<std::vector<unsigned char>>();
    if (sized) {
      buffer->resize(bytes);
    } else {
      buffer->reserve(bytes);
    }
    return buffer.release();
  } catch (const std::bad_alloc&) {
    return nullptr;
  }
}

/// The wrapper (WalFile or DbFile) SQLite's handle `f` is.
template <class Handle>
Handle& as(sqlite3_file* f) {
  return *reinterpret_cast<Handle*>(f);
}
/// The default VFS's methods for the file a wrapper wraps.
template <class Handle>
const sqlite3_io_methods& real(const Handle& h) {
  return *h.real->pMethods;
}

/// `pending`, the bytes for offsets from `start`, passed on to `real` in one write (counted in
/// `calls`), then emptied whatever the result.
int passOn(sqlite3_file* real, std::vector<unsigned char>& pending, sqlite3_int64 start,
           std::atomic<std::uint64_t>& calls) {
  calls.fetch_add(1, std::memory_order_relaxed);
  const int rc =
      real->pMethods->xWrite(real, pending.data(), static_cast<int>(pending.size()), start);
  pending.clear();
  return rc;
}

/// Passes the buffered frames on in one write. On failure they are dropped: the transaction
/// they belong to fails with the error, and SQLite never reads frames past its last commit.
int flush(WalFile& w) {
  w.commit_frame_open = false;
  if (w.pending->empty()) return SQLITE_OK;
  // The run's end, even below an earlier one: after the log restarted, its frames are the
  // file's new content.
  w.written_end = w.start + static_cast<sqlite3_int64>(w.pending->size());
  return passOn(w.real, *w.pending, w.start, system_writes);
}

/// The close of either wrapper: what it gathered passed on, the file closed, its buffers freed;
/// the first failure is the result.
template <class Handle>
int closeWrapped(sqlite3_file* f) {
  Handle& h = as<Handle>(f);
  const int flushed = flush(h);
  const int closed = real(h).xClose(h.real);
  delete h.pending;
  h.pending = nullptr;
  if constexpr (requires { h.ahead; }) {
    delete h.ahead;
    h.ahead = nullptr;
  }
  return flushed != SQLITE_OK ? flushed : closed;
}

/// The default VFS's `Method` on the file of either wrapper, once what it gathered is passed on.
template <class Handle, auto Method, typename... Args>
int afterFlush(sqlite3_file* f, Args... args) {
  Handle& h = as<Handle>(f);
  if (const int rc = flush(h); rc != SQLITE_OK) return rc;
  return (real(h).*Method)(h.real, args...);
}

/// The default VFS's `Method` as it is, for the methods that only describe the file or device
/// (or, for the database, touch only its shared memory).
template <class Handle, auto Method, typename Result, typename... Args>
Result forward(sqlite3_file* f, Args... args) {
  Handle& h = as<Handle>(f);
  return (real(h).*Method)(h.real, args...);
}

bool isCommitFrameHeader(const void* data, int amount) {
  if (amount != kFrameHeaderBytes) return false;
  const auto* b = static_cast<const unsigned char*>(data);
  return (b[4] | b[5] | b[6] | b[7]) != 0;  // "for commit records, the size of the database"
}

int walWrite(sqlite3_file* f, const void* data, int amount, sqlite3_int64 offset) {
  WalFile& w = as<WalFile>(f);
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

bool holds(const WalFile& w, sqlite3_int64 offset, int amount) {
  return w.ahead_bytes > 0 && offset >= w.ahead_start &&
         offset + amount <= w.ahead_start + static_cast<sqlite3_int64>(w.ahead_bytes);
}

/// A read of the log. In a copy pass SQLite reads one page a call, each page's latest frame in
/// page order, which for the pages a lot appends is the log's own order: from the second of
/// two frames read one after the other, the file is read ahead, up to kBufferBytes a call
/// (fifteen 8 KiB frames), and later reads of the same pass are served from what was read. A
/// page whose frame does not follow the last one read is read alone: a short trial's commit is
/// mostly pages rewritten far apart, and reading ahead at each of those took the batch of
/// 10,000 short trials 3.58 CPU-s against 3.45 (docs/benchmarks.md, "fifteenth session"). What is
/// read ahead is the file's content: a pass reads only frames committed before it began, which
/// nothing rewrites until the pass is over (the log restarts only once every frame is in the
/// database), and bytes read ahead past those are never served. A new pass starts with nothing read
/// ahead. Any other read goes to the file.
int walRead(sqlite3_file* f, void* data, int amount, sqlite3_int64 offset) {
  WalFile& w = as<WalFile>(f);
  if (const int rc = flush(w); rc != SQLITE_OK) return rc;
  if (t_copy_pass != 0 && amount > 0) {
    copy_reads.fetch_add(1, std::memory_order_relaxed);
    if (w.ahead_pass != t_copy_pass) {
      w.ahead_bytes = 0;
      w.ahead_pass = t_copy_pass;
      w.ahead_next = -1;
      if (real(w).xFileSize(w.real, &w.ahead_limit) != SQLITE_OK) w.ahead_limit = 0;
    }
    const bool follows = offset == w.ahead_next;
    w.ahead_next = offset + amount + kFrameHeaderBytes;
    if (follows && !holds(w, offset, amount)) {
      w.ahead_bytes = 0;
      const sqlite3_int64 length =
          std::min(static_cast<sqlite3_int64>(kBufferBytes), w.ahead_limit - offset);
      if (length >= amount) {
        copy_system_reads.fetch_add(1, std::memory_order_relaxed);
        // On failure nothing is kept: the read below reports the error, if it is one.
        if (real(w).xRead(w.real, w.ahead->data(), static_cast<int>(length), offset) == SQLITE_OK) {
          w.ahead_start = offset;
          w.ahead_bytes = static_cast<std::size_t>(length);
        }
      }
    }
    if (holds(w, offset, amount)) {
      std::memcpy(data, w.ahead->data() + (offset - w.ahead_start),
                  static_cast<std::size_t>(amount));
      return SQLITE_OK;
    }
    copy_system_reads.fetch_add(1, std::memory_order_relaxed);
  }
  return real(w).xRead(w.real, data, amount, offset);
}

int walTruncate(sqlite3_file* f, sqlite3_int64 size) {
  WalFile& w = as<WalFile>(f);
  if (const int rc = flush(w); rc != SQLITE_OK) return rc;
  w.written_end = std::min(w.written_end, size);
  return real(w).xTruncate(w.real, size);
}

// A log file has no shared memory and no memory map of its own (SQLite asks those of the
// database file), so its methods stop at version 1.
constexpr sqlite3_io_methods kWalMethods = {
    1,
    closeWrapped<WalFile>,
    walRead,
    walWrite,
    walTruncate,
    afterFlush<WalFile, &sqlite3_io_methods::xSync, int>,
    afterFlush<WalFile, &sqlite3_io_methods::xFileSize, sqlite3_int64*>,
    afterFlush<WalFile, &sqlite3_io_methods::xLock, int>,
    afterFlush<WalFile, &sqlite3_io_methods::xUnlock, int>,
    afterFlush<WalFile, &sqlite3_io_methods::xCheckReservedLock, int*>,
    afterFlush<WalFile, &sqlite3_io_methods::xFileControl, int, void*>,
    forward<WalFile, &sqlite3_io_methods::xSectorSize, int>,
    forward<WalFile, &sqlite3_io_methods::xDeviceCharacteristics, int>,
    nullptr,
    nullptr,
    nullptr,
    nullptr,
    nullptr,
    nullptr};

int flush(DbFile& d) {
  return d.pending->empty() ? SQLITE_OK : passOn(d.real, *d.pending, d.start, copy_system_writes);
}

/// A write to the database. In a copy pass that grows the file (SQLite then hints the size it
/// grows to, SQLITE_FCNTL_SIZE_HINT) SQLite writes one page a call in page order, and the pages
/// a lot appends are contiguous: they are gathered, up to kBufferBytes, and passed on when the
/// next write does not follow them, when the buffer is full, before any other operation on
/// the file, and at once with the page that ends the file. A failure is thus always the result
/// of a write call of the pass (this one, or the one that ends the file), and SQLite then stops
/// the pass and records nothing of it as copied. The one exception is a pass that does not
/// write the file's last page (it copies only part of the log, because a reader still uses
/// older frames): its last pages go out at SQLITE_FCNTL_CKPT_DONE (dbFileControl).
int dbWrite(sqlite3_file* f, const void* data, int amount, sqlite3_int64 offset) {
  DbFile& d = as<DbFile>(f);
  const auto bytes = static_cast<std::size_t>(amount);
  if (d.grows_to == 0 || bytes > kBufferBytes) {
    if (const int rc = flush(d); rc != SQLITE_OK) return rc;
    return real(d).xWrite(d.real, data, amount, offset);
  }
  copy_writes.fetch_add(1, std::memory_order_relaxed);
  const bool follows = !d.pending->empty() &&
                       offset == d.start + static_cast<sqlite3_int64>(d.pending->size()) &&
                       d.pending->size() + bytes <= kBufferBytes;
  if (!follows) {
    if (const int rc = flush(d); rc != SQLITE_OK) return rc;
    d.start = offset;
  }
  const auto* p = static_cast<const unsigned char*>(data);
  d.pending->insert(d.pending->end(), p, p + amount);
  if (offset + amount >= d.grows_to) return flush(d);  // the file's last page: the pass is done
  return SQLITE_OK;
}

int dbFileControl(sqlite3_file* f, int op, void* arg) {
  DbFile& d = as<DbFile>(f);
  const int flushed = flush(d);
  switch (op) {
    case SQLITE_FCNTL_CKPT_START:
      d.in_pass = true;
      d.grows_to = 0;
      t_copy_pass = copy_passes.fetch_add(1, std::memory_order_relaxed) + 1;
      break;
    case SQLITE_FCNTL_SIZE_HINT:
      if (d.in_pass && flushed == SQLITE_OK) d.grows_to = *static_cast<sqlite3_int64*>(arg);
      break;
    case SQLITE_FCNTL_CKPT_DONE:
      d.in_pass = false;
      d.grows_to = 0;
      t_copy_pass = 0;
      if (flushed != SQLITE_OK) {
        // SQLite ignores this call's result and next records the pass as copied, though its
        // last pages are not in the file: going on would lose them once the log restarts.
        // Stopping here leaves the database and its log as they were before the pass, which
        // the next open (or the next pass) copies again.
        std::fprintf(stderr,
                     "rapid: cannot write the database file in a checkpoint (%s); stopped "
                     "before SQLite recorded it, the database and its log are intact\n",
                     sqlite3_errstr(flushed));
        std::abort();
      }
      break;
    default:
      break;
  }
  if (flushed != SQLITE_OK) return flushed;
  return real(d).xFileControl(d.real, op, arg);
}

constexpr sqlite3_io_methods kDbMethods = {
    3,
    closeWrapped<DbFile>,
    afterFlush<DbFile, &sqlite3_io_methods::xRead, void*, int, sqlite3_int64>,
    dbWrite,
    afterFlush<DbFile, &sqlite3_io_methods::xTruncate, sqlite3_int64>,
    afterFlush<DbFile, &sqlite3_io_methods::xSync, int>,
    afterFlush<DbFile, &sqlite3_io_methods::xFileSize, sqlite3_int64*>,
    afterFlush<DbFile, &sqlite3_io_methods::xLock, int>,
    afterFlush<DbFile, &sqlite3_io_methods::xUnlock, int>,
    afterFlush<DbFile, &sqlite3_io_methods::xCheckReservedLock, int*>,
    dbFileControl,
    forward<DbFile, &sqlite3_io_methods::xSectorSize, int>,
    forward<DbFile, &sqlite3_io_methods::xDeviceCharacteristics, int>,
    afterFlush<DbFile, &sqlite3_io_methods::xShmMap, int, int, int, void volatile**>,
    afterFlush<DbFile, &sqlite3_io_methods::xShmLock, int, int, int>,
    forward<DbFile, &sqlite3_io_methods::xShmBarrier, void>,
    afterFlush<DbFile, &sqlite3_io_methods::xShmUnmap, int>,
    afterFlush<DbFile, &sqlite3_io_methods::xFetch, sqlite3_int64, int, void**>,
    forward<DbFile, &sqlite3_io_methods::xUnfetch, int, sqlite3_int64, void*>};

/// The handle begins its life in the memory SQLite allocated for it (szOsFile bytes): the
/// wrapper `Handle`, then the default VFS's file for `name`, opened here. Its methods stay unset
/// until the caller has it ready (SQLite never closes a handle without methods). nullptr, with
/// the default VFS's result in `rc`, when that open fails.
template <class Handle>
Handle* openWrapped(sqlite3_filename name, sqlite3_file* file, int flags, int* out_flags, int& rc) {
  auto& h = *new (file) Handle{};
  h.base.pMethods = nullptr;
  h.real = reinterpret_cast<sqlite3_file*>(reinterpret_cast<char*>(file) + kRealOffset);
  h.real->pMethods = nullptr;
  rc = real_vfs->xOpen(real_vfs, name, h.real, flags, out_flags);
  if (rc != SQLITE_OK) {
    if (h.real->pMethods != nullptr) h.real->pMethods->xClose(h.real);
    return nullptr;
  }
  return &h;
}

int openDb(sqlite3_filename name, sqlite3_file* file, int flags, int* out_flags) {
  int rc = SQLITE_OK;
  auto* opened = openWrapped<DbFile>(name, file, flags, out_flags, rc);
  if (opened == nullptr) return rc;
  DbFile& d = *opened;
  if (d.real->pMethods->iVersion < 3) {  // the methods above forward all of version 3
    d.real->pMethods->xClose(d.real);
    return SQLITE_CANTOPEN;
  }
  // Room for a whole gathered write from the start, so that no write allocates (nothing may
  // throw through SQLite's C frames).
  d.pending = bufferOf(kBufferBytes, false);
  if (d.pending == nullptr) {
    d.real->pMethods->xClose(d.real);
    return SQLITE_NOMEM;
  }
  d.start = 0;
  d.in_pass = false;
  d.grows_to = 0;
  d.base.pMethods = &kDbMethods;
  return SQLITE_OK;
}

int walAppendOpen(sqlite3_vfs* /*vfs*/, sqlite3_filename name, sqlite3_file* file, int flags,
                  int* out_flags) {
  if ((flags & SQLITE_OPEN_MAIN_DB) != 0) return openDb(name, file, flags, out_flags);
  if ((flags & SQLITE_OPEN_WAL) == 0) {
    // Everything but a database and its log is the default VFS's own file, in the same memory:
    // no indirection.
    return real_vfs->xOpen(real_vfs, name, file, flags, out_flags);
  }
  int rc = SQLITE_OK;
  auto* opened = openWrapped<WalFile>(name, file, flags, out_flags, rc);
  if (opened == nullptr) return rc;
  WalFile& w = *opened;
  w.pending = bufferOf(kBufferBytes, false);
  w.ahead = bufferOf(kBufferBytes, true);
  if (w.pending == nullptr || w.ahead == nullptr) {
    delete w.pending;
    delete w.ahead;
    w.real->pMethods->xClose(w.real);
    return SQLITE_NOMEM;
  }
  w.ahead_bytes = 0;
  w.ahead_start = 0;
  w.ahead_limit = 0;
  w.ahead_next = -1;
  w.ahead_pass = 0;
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
          system_writes.load(std::memory_order_relaxed),
          copy_reads.load(std::memory_order_relaxed),
          copy_system_reads.load(std::memory_order_relaxed),
          copy_writes.load(std::memory_order_relaxed),
          copy_system_writes.load(std::memory_order_relaxed)};
}

}  // namespace rapid::store
