#pragma once
// A SQLite VFS that writes a transaction's WAL frames in a few system calls instead of two a
// frame, and a checkpoint's copies in a few calls instead of two a page (docs/store.md, "The
// log's writes"; docs/benchmarks.md, "Issue 15, twelfth session" and "fifteenth session").
//
// SQLite appends a frame to the write-ahead log as two pwrite calls: its 24-byte header, then
// its page. On this project's paravirtualised VM a call costs more than copying a 16 KiB page
// (tests/bench/io_costs.c), and a trial's commit is 10-25 frames. This VFS wraps the default
// one and, for WAL files only, gathers frames appended one after another in a buffer and
// passes them on together, up to the default VFS's largest write (0x1ffff bytes: fifteen
// frames of 8 KiB pages, seven of 16 KiB):
//   - at the end of the commit frame (its header's "database size" field is non-zero), inside
//     that frame's own xWrite, so a failure is that write's error and the transaction fails as
//     it would without the buffer; the commit becomes visible to other connections only after
//     (SQLite publishes it in the wal-index once every frame is written);
//   - before any other operation on the file (read, sync, truncate, size, lock, file control,
//     close), before a write that does not append to the buffer, and when the buffer is full.
// A write that does not start a frame past what was already passed on (SQLite rewriting a
// frame or a checksum in place, inside a transaction whose frames spilled early) goes through
// at once, in order. So whenever anything can look at the file (SQLite, another connection,
// another process, recovery after a crash) it holds exactly what SQLite wrote: a kill
// mid-transaction loses only frames no committed transaction needs.
//
// A checkpoint copies each page's latest frame from the log to the database with one 8 KiB
// read and one write call a page, in page order, between SQLITE_FCNTL_CKPT_START and
// SQLITE_FCNTL_CKPT_DONE on the database file (wal.c, walCheckpoint). For the pages a lot
// appends that is the log's order and the database's: the VFS reads the log ahead during such
// a pass (up to the same 0x1ffff bytes a call; what a pass reads nothing rewrites before it
// ends) and, in a pass that grows the database, gathers contiguous page writes and passes them
// on together, at the latest with the page that ends the file, so that a failure is a write
// call's error and SQLite records nothing of the pass. A pass that does not reach the file's
// end (a reader still uses older frames) passes its last pages on at CKPT_DONE, whose result
// SQLite ignores before recording the pass: if that write fails the process stops there
// (abort, with a message), leaving the database and its log as before the pass. The
// shared-memory index and every other file are the default VFS's own, untouched.

#include <cstdint>
#include <string>

namespace rapid::store {

/// The VFS's name, registered (once, thread-safe) on first call; pass it to sqlite3_open_v2 or
/// SQLite::Database. Throws std::runtime_error when SQLite has no default VFS to wrap.
const char* walAppendVfsName();

/// What the VFS did since the process started (all connections): for tests and benchmarks.
struct WalAppendCounts {
  std::uint64_t requested_writes = 0;    ///< WAL writes SQLite asked for (headers, pages, ...)
  std::uint64_t system_writes = 0;       ///< writes passed on to the default VFS for them
  std::uint64_t copy_reads = 0;          ///< log reads of checkpoint copy passes asked for
  std::uint64_t copy_system_reads = 0;   ///< reads passed on to the default VFS for them
  std::uint64_t copy_writes = 0;         ///< database writes of copy passes that grow it, asked for
  std::uint64_t copy_system_writes = 0;  ///< writes passed on to the default VFS for them
};
WalAppendCounts walAppendCounts();

}  // namespace rapid::store
