#include "app/sqlite_db.h"

#include <sqlite3.h>

#include <utility>

namespace rapid::app::sqlite {

namespace {

std::string describe(sqlite3* db, int rc, std::string_view what, std::string_view sql) {
  std::string msg(what);
  msg += ": ";
  msg += db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
  msg += " (sqlite code " + std::to_string(rc) + ")";
  if (!sql.empty()) {
    msg += " in SQL: ";
    msg += sql;
  }
  return msg;
}

}  // namespace

bool Error::isBusy() const {
  const int primary = code_ & 0xff;
  return primary == SQLITE_BUSY || primary == SQLITE_LOCKED;
}

bool Error::isUniqueViolation() const {
  return code_ == SQLITE_CONSTRAINT_UNIQUE || code_ == SQLITE_CONSTRAINT_PRIMARYKEY;
}

Connection::Connection(const std::string& path) : path_(path) {
  const int rc =
      sqlite3_open_v2(path.c_str(), &db_,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    const std::string msg = describe(db_, rc, "cannot open database '" + path + "'", {});
    sqlite3_close_v2(db_);
    db_ = nullptr;
    throw Error(rc, msg);
  }
  sqlite3_extended_result_codes(db_, 1);
}

Connection::~Connection() {
  // Statements are RAII too and finalize before their connection in every owner; close_v2 defers
  // the close if one is somehow still alive, rather than leaking the handle.
  if (db_ != nullptr) sqlite3_close_v2(db_);
}

Connection::Connection(Connection&& other) noexcept
    : db_(std::exchange(other.db_, nullptr)), path_(std::move(other.path_)) {}

Connection& Connection::operator=(Connection&& other) noexcept {
  if (this != &other) {
    if (db_ != nullptr) sqlite3_close_v2(db_);
    db_ = std::exchange(other.db_, nullptr);
    path_ = std::move(other.path_);
  }
  return *this;
}

void Connection::exec(std::string_view sql) {
  const std::string text(sql);
  char* err = nullptr;
  const int rc = sqlite3_exec(db_, text.c_str(), nullptr, nullptr, &err);
  if (rc != SQLITE_OK) {
    std::string msg = "sqlite3_exec failed on '" + path_ + "': ";
    msg += err != nullptr ? err : sqlite3_errstr(rc);
    msg += " (sqlite code " + std::to_string(rc) + ") in SQL: " + text;
    sqlite3_free(err);
    throw Error(sqlite3_extended_errcode(db_), msg);
  }
}

Statement Connection::prepare(std::string_view sql) {
  return Statement(db_, sql);
}

std::int64_t Connection::queryInt(std::string_view sql) {
  Statement st = prepare(sql);
  if (!st.step() || st.isNull(0)) {
    throw Error(SQLITE_ERROR, "query returned no integer: " + std::string(sql));
  }
  return st.getInt(0);
}

std::int64_t Connection::lastInsertRowId() const {
  return sqlite3_last_insert_rowid(db_);
}

void Connection::setBusyTimeout(int milliseconds) {
  const int rc = sqlite3_busy_timeout(db_, milliseconds);
  if (rc != SQLITE_OK) throw Error(rc, describe(db_, rc, "sqlite3_busy_timeout", {}));
}

Statement::Statement(sqlite3* db, std::string_view sql) : db_(db), sql_(sql) {
  const int rc =
      sqlite3_prepare_v2(db_, sql_.data(), static_cast<int>(sql_.size()), &stmt_, nullptr);
  if (rc != SQLITE_OK) fail(rc, "cannot prepare statement");
}

Statement::~Statement() {
  if (stmt_ != nullptr) sqlite3_finalize(stmt_);
}

Statement::Statement(Statement&& other) noexcept
    : db_(other.db_), stmt_(std::exchange(other.stmt_, nullptr)), sql_(std::move(other.sql_)) {}

void Statement::fail(int rc, std::string_view what) const {
  const int code = db_ != nullptr ? sqlite3_extended_errcode(db_) : rc;
  throw Error(code, describe(db_, rc, what, sql_));
}

Statement& Statement::bind(int index, double value) {
  const int rc = sqlite3_bind_double(stmt_, index, value);
  if (rc != SQLITE_OK) fail(rc, "cannot bind parameter " + std::to_string(index));
  return *this;
}

Statement& Statement::bind(int index, std::int64_t value) {
  const int rc = sqlite3_bind_int64(stmt_, index, value);
  if (rc != SQLITE_OK) fail(rc, "cannot bind parameter " + std::to_string(index));
  return *this;
}

Statement& Statement::bind(int index, std::string_view text) {
  const int rc =
      sqlite3_bind_text64(stmt_, index, text.data(), text.size(), SQLITE_TRANSIENT, SQLITE_UTF8);
  if (rc != SQLITE_OK) fail(rc, "cannot bind parameter " + std::to_string(index));
  return *this;
}

Statement& Statement::bindBlob(int index, std::string_view bytes) {
  // An empty blob must stay a zero-length blob, not NULL: SQLite binds NULL for a null pointer.
  static const char kEmpty = 0;
  const char* data = bytes.empty() ? &kEmpty : bytes.data();
  const int rc = sqlite3_bind_blob64(stmt_, index, data, bytes.size(), SQLITE_TRANSIENT);
  if (rc != SQLITE_OK) fail(rc, "cannot bind parameter " + std::to_string(index));
  return *this;
}

Statement& Statement::bindNull(int index) {
  const int rc = sqlite3_bind_null(stmt_, index);
  if (rc != SQLITE_OK) fail(rc, "cannot bind parameter " + std::to_string(index));
  return *this;
}

bool Statement::step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  // Reset so the statement is reusable after the caller handles the error.
  sqlite3_reset(stmt_);
  fail(rc, "statement failed");
}

void Statement::run() {
  if (step()) {
    reset();
    throw Error(SQLITE_MISUSE, "statement returned rows where none were expected: " + sql_);
  }
  reset();
}

void Statement::reset() {
  sqlite3_reset(stmt_);  // its return code repeats the last step's error, already reported
  sqlite3_clear_bindings(stmt_);
}

bool Statement::isNull(int column) const {
  return sqlite3_column_type(stmt_, column) == SQLITE_NULL;
}

double Statement::getDouble(int column) const {
  return sqlite3_column_double(stmt_, column);
}

std::int64_t Statement::getInt(int column) const {
  return sqlite3_column_int64(stmt_, column);
}

std::string Statement::getText(int column) const {
  const auto* text = sqlite3_column_text(stmt_, column);
  const int n = sqlite3_column_bytes(stmt_, column);
  if (text == nullptr) return {};
  return {reinterpret_cast<const char*>(text), static_cast<std::size_t>(n)};
}

std::string Statement::getBlob(int column) const {
  const void* data = sqlite3_column_blob(stmt_, column);
  const int n = sqlite3_column_bytes(stmt_, column);
  if (data == nullptr) return {};
  return {static_cast<const char*>(data), static_cast<std::size_t>(n)};
}

std::optional<double> Statement::getOptDouble(int column) const {
  if (isNull(column)) return std::nullopt;
  return getDouble(column);
}

std::optional<std::int64_t> Statement::getOptInt(int column) const {
  if (isNull(column)) return std::nullopt;
  return getInt(column);
}

std::optional<std::string> Statement::getOptText(int column) const {
  if (isNull(column)) return std::nullopt;
  return getText(column);
}

Transaction::Transaction(Connection& connection) : connection_(connection) {
  connection_.exec("BEGIN IMMEDIATE");
}

Transaction::~Transaction() {
  if (!done_) {
    try {
      connection_.exec("ROLLBACK");
    } catch (const Error&) {
      // SQLite may already have rolled back (e.g. after SQLITE_FULL); nothing is left to undo,
      // and a destructor must not throw.
    }
  }
}

void Transaction::commit() {
  connection_.exec("COMMIT");
  done_ = true;
}

}  // namespace rapid::app::sqlite
