#include "db/sqlite_util.h"

#include <climits>
#include <cmath>
#include <limits>
#include <utility>

namespace testbed::db {

void fail(sqlite3* db, std::string_view context) {
  std::string msg(context);
  msg += ": ";
  msg += db ? sqlite3_errmsg(db) : "out of memory";
  throw DbError(msg, db ? sqlite3_extended_errcode(db) : SQLITE_NOMEM);
}

void exec(sqlite3* db, const char* sql, std::string_view context) {
  if (sqlite3_exec(db, sql, nullptr, nullptr, nullptr) != SQLITE_OK) fail(db, context);
}

DbHandle open_db(const std::string& path, int flags) {
  sqlite3* raw = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &raw, flags | SQLITE_OPEN_EXRESCODE, nullptr);
  DbHandle db(raw);
  if (rc != SQLITE_OK) fail(db.get(), "open " + path);
  return db;
}

// ------------------------------------------------------------------------------ Stmt

Stmt::Stmt(sqlite3* db, std::string_view sql, std::string context) : context_(std::move(context)) {
  if (sql.size() > INT_MAX) throw DbError(context_ + ": statement too long");
  const char* tail = nullptr;
  if (sqlite3_prepare_v3(db, sql.data(), static_cast<int>(sql.size()), SQLITE_PREPARE_PERSISTENT,
                         &stmt_, &tail) != SQLITE_OK)
    fail(db, context_);
  if (!stmt_) throw DbError(context_ + ": empty statement");
}

Stmt::Stmt(Stmt&& o) noexcept
    : stmt_(std::exchange(o.stmt_, nullptr)), context_(std::move(o.context_)) {}

Stmt& Stmt::operator=(Stmt&& o) noexcept {
  if (this != &o) {
    sqlite3_finalize(stmt_);
    stmt_ = std::exchange(o.stmt_, nullptr);
    context_ = std::move(o.context_);
  }
  return *this;
}

Stmt::~Stmt() { sqlite3_finalize(stmt_); }

Stmt Stmt::adopt(sqlite3_stmt* stmt, std::string context) {
  Stmt s;
  s.stmt_ = stmt;
  s.context_ = std::move(context);
  return s;
}

sqlite3_stmt* Stmt::release() { return std::exchange(stmt_, nullptr); }

void Stmt::check_bind(int rc, int i) {
  if (rc == SQLITE_OK) return;
  const std::string context = context_ + ": parameter " + std::to_string(i);
  sqlite3* db = sqlite3_db_handle(stmt_);
  const std::string msg = sqlite3_errmsg(db);
  reset();  // no half-bound statement (and no pointer to the caller's text) stays behind
  throw DbError(context + ": " + msg, rc);
}

Stmt& Stmt::bind(int i, std::int64_t v) {
  check_bind(sqlite3_bind_int64(stmt_, i, v), i);
  return *this;
}

Stmt& Stmt::bind(int i, double v) {
  check_bind(sqlite3_bind_double(stmt_, i, v), i);
  return *this;
}

Stmt& Stmt::bind_text(int i, std::string_view v, void (*lifetime)(void*)) {
  if (v.size() > INT_MAX) {
    reset();
    throw DbError(context_ + ": parameter " + std::to_string(i) + " too long");
  }
  // data() of an empty view may be null, which SQLite would bind as NULL.
  const char* p = v.empty() ? "" : v.data();
  check_bind(sqlite3_bind_text(stmt_, i, p, static_cast<int>(v.size()), lifetime), i);
  return *this;
}

Stmt& Stmt::bind(int i, std::string_view v) { return bind_text(i, v, SQLITE_STATIC); }

Stmt& Stmt::bind_copy(int i, std::string_view v) { return bind_text(i, v, SQLITE_TRANSIENT); }

Stmt& Stmt::bind_null(int i) {
  check_bind(sqlite3_bind_null(stmt_, i), i);
  return *this;
}

Stmt& Stmt::bind_opt(int i, const std::optional<double>& v) {
  return v ? bind(i, *v) : bind_null(i);
}

Stmt& Stmt::bind_opt(int i, const std::optional<std::string>& v) {
  return v ? bind(i, std::string_view(*v)) : bind_null(i);
}

bool Stmt::step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  fail(sqlite3_db_handle(stmt_), context_);
}

void Stmt::reset() {
  if (!stmt_) return;
  sqlite3_reset(stmt_);  // its return code repeats the step's error, already reported
  sqlite3_clear_bindings(stmt_);
}

void Stmt::run() {
  Scope s(*this);
  while (step()) {
  }
}

bool Stmt::is_null(int col) const { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }

std::int64_t Stmt::int64(int col) const { return sqlite3_column_int64(stmt_, col); }

double Stmt::real(int col) const { return sqlite3_column_double(stmt_, col); }

double Stmt::real_or_nan(int col) const {
  return is_null(col) ? std::numeric_limits<double>::quiet_NaN() : real(col);
}

std::string Stmt::text(int col) const {
  const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(stmt_, col));
  return p ? std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(stmt_, col)))
           : std::string();
}

std::optional<double> Stmt::opt_real(int col) const {
  if (is_null(col)) return std::nullopt;
  return real(col);
}

std::optional<std::string> Stmt::opt_text(int col) const {
  if (is_null(col)) return std::nullopt;
  return text(col);
}

// ----------------------------------------------------------------- transactions

Savepoint::Savepoint(sqlite3* db) : db_(db) { exec(db_, "SAVEPOINT testbed", "savepoint"); }

Savepoint::~Savepoint() {
  if (open_) sqlite3_exec(db_, "ROLLBACK TO testbed; RELEASE testbed", nullptr, nullptr, nullptr);
}

void Savepoint::release() {
  exec(db_, "RELEASE testbed", "release savepoint");
  open_ = false;
}

Transaction::Transaction(sqlite3* db) : db_(db) { exec(db_, "BEGIN IMMEDIATE", "begin"); }

Transaction::~Transaction() {
  if (open_) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
}

void Transaction::commit() {
  exec(db_, "COMMIT", "commit");
  open_ = false;
}

}  // namespace testbed::db
