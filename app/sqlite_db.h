#pragma once
// A small RAII layer over the SQLite C API: Connection, Statement, Transaction. Every return code
// is checked; an Error carries the SQL text (when there is one) and sqlite3_errmsg.
//
// Hand-rolled rather than SQLiteCpp because Debian ships no SQLiteCpp development package and
// the store needs only these three classes.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

struct sqlite3;
struct sqlite3_stmt;

namespace rapid::app::sqlite {

/// A failed SQLite call. `code()` is the (extended) SQLite result code.
class Error : public std::runtime_error {
 public:
  Error(int code, const std::string& what) : std::runtime_error(what), code_(code) {}
  [[nodiscard]] int code() const { return code_; }
  /// SQLITE_BUSY / SQLITE_LOCKED: another connection holds the lock past the busy timeout.
  [[nodiscard]] bool isBusy() const;
  /// A UNIQUE / PRIMARY KEY constraint failed.
  [[nodiscard]] bool isUniqueViolation() const;

 private:
  int code_;
};

class Statement;

class Connection {
 public:
  /// Opens (creating if missing) the database at `path`; ":memory:" gives an in-memory database.
  explicit Connection(const std::string& path);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;
  Connection(Connection&& other) noexcept;
  Connection& operator=(Connection&& other) noexcept;

  /// Runs one or more statements that return no rows of interest.
  void exec(std::string_view sql);
  [[nodiscard]] Statement prepare(std::string_view sql);
  /// Runs a query whose first row, first column is an integer (e.g. a PRAGMA or COUNT(*)).
  [[nodiscard]] std::int64_t queryInt(std::string_view sql);
  [[nodiscard]] std::int64_t lastInsertRowId() const;
  void setBusyTimeout(int milliseconds);
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] sqlite3* handle() const { return db_; }

 private:
  sqlite3* db_ = nullptr;
  std::string path_;
};

class Statement {
 public:
  Statement(sqlite3* db, std::string_view sql);
  ~Statement();
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&&) = delete;

  // Parameters are 1-based, as in SQLite. Each returns *this so binds chain.
  Statement& bind(int index, double value);
  Statement& bind(int index, std::int64_t value);
  Statement& bind(int index, int value) { return bind(index, static_cast<std::int64_t>(value)); }
  Statement& bind(int index, std::string_view text);
  Statement& bind(int index, const char* text) { return bind(index, std::string_view(text)); }
  Statement& bind(int index, const std::string& text) {
    return bind(index, std::string_view(text));
  }
  Statement& bindBlob(int index, std::string_view bytes);
  Statement& bindNull(int index);
  template <typename T>
  Statement& bind(int index, const std::optional<T>& value) {
    return value ? bind(index, *value) : bindNull(index);
  }

  /// Advances; true while a row is available, false when done. Throws on any error.
  bool step();
  /// Steps a statement that must not return rows (INSERT/UPDATE/DELETE), then resets it.
  void run();
  void reset();

  // Columns are 0-based, as in SQLite.
  [[nodiscard]] bool isNull(int column) const;
  [[nodiscard]] double getDouble(int column) const;
  [[nodiscard]] std::int64_t getInt(int column) const;
  [[nodiscard]] std::string getText(int column) const;
  [[nodiscard]] std::string getBlob(int column) const;
  [[nodiscard]] std::optional<double> getOptDouble(int column) const;
  [[nodiscard]] std::optional<std::int64_t> getOptInt(int column) const;
  [[nodiscard]] std::optional<std::string> getOptText(int column) const;

 private:
  [[noreturn]] void fail(int rc, std::string_view what) const;
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
  std::string sql_;
};

/// BEGIN IMMEDIATE on construction (the write lock is taken up front, so two writers queue on the
/// busy timeout instead of deadlocking on a read-to-write upgrade); ROLLBACK in the destructor
/// unless commit() ran.
class Transaction {
 public:
  explicit Transaction(Connection& connection);
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit();

 private:
  Connection& connection_;
  bool done_ = false;
};

}  // namespace rapid::app::sqlite
