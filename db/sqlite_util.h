// A thin RAII layer over the SQLite C API. Values reach SQL only through bind(): no SQL
// text is ever built from data. Every failure is a DbError("context: SQLite's message").
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "db/store.h"

namespace testbed::db {

// Throws DbError("context: <SQLite's message for db>").
[[noreturn]] void fail(sqlite3* db, std::string_view context);

// Runs fixed SQL (one or more statements, no parameters), discarding any rows.
void exec(sqlite3* db, const char* sql, std::string_view context);

// Closes a connection; statements still open (a SampleCursor) keep it alive until
// they are finalized (sqlite3_close_v2).
struct CloseDb {
  void operator()(sqlite3* db) const { sqlite3_close_v2(db); }
};
using DbHandle = std::unique_ptr<sqlite3, CloseDb>;

// Opens `path` with SQLITE_OPEN_* `flags` (SQLITE_OPEN_EXRESCODE is added).
DbHandle open_db(const std::string& path, int flags);

// One prepared statement. Parameters are numbered from 1, columns from 0.
// Text is bound without copying (SQLITE_STATIC): the bound string must outlive the step,
// and reset() clears the bindings so no dangling pointer stays behind.
class Stmt {
 public:
  Stmt() = default;
  Stmt(sqlite3* db, std::string_view sql, std::string context);  // prepares; throws DbError
  Stmt(Stmt&& o) noexcept;
  Stmt& operator=(Stmt&& o) noexcept;
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  ~Stmt();

  sqlite3_stmt* get() const { return stmt_; }
  static Stmt adopt(sqlite3_stmt* stmt, std::string context);  // takes ownership
  sqlite3_stmt* release();                                     // the caller finalizes it
  const std::string& context() const { return context_; }

  Stmt& bind(int i, std::int64_t v);
  Stmt& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  Stmt& bind(int i, double v);  // NaN is stored as NULL (SQLite has no NaN)
  Stmt& bind(int i, std::string_view v);
  Stmt& bind_copy(int i, std::string_view v);  // SQLite keeps its own copy (SQLITE_TRANSIENT)
  Stmt& bind_null(int i);
  Stmt& bind_opt(int i, const std::optional<double>& v);
  Stmt& bind_opt(int i, const std::optional<std::string>& v);

  bool step();   // true: a row is ready; false: done. Throws DbError.
  void reset();  // ready to run again, bindings cleared; never throws
  void run();    // step to the end, then reset (also when it throws)

  bool is_null(int col) const;
  std::int64_t int64(int col) const;
  double real(int col) const;         // NULL reads as 0
  double real_or_nan(int col) const;  // NULL reads as NaN
  std::string text(int col) const;    // NULL reads as ""
  std::optional<double> opt_real(int col) const;
  std::optional<std::string> opt_text(int col) const;

  // Resets the statement when the scope ends, also on an exception.
  class Scope {
   public:
    explicit Scope(Stmt& s) : s_(s) {}
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;
    ~Scope() { s_.reset(); }

   private:
    Stmt& s_;
  };
  [[nodiscard]] Scope scope() { return Scope(*this); }

 private:
  void check_bind(int rc, int i);
  Stmt& bind_text(int i, std::string_view v, void (*lifetime)(void*));
  sqlite3_stmt* stmt_ = nullptr;
  std::string context_;
};

// RAII savepoint: nests inside an open transaction, or starts (and ends) one.
// Rolled back when destroyed before release().
class Savepoint {
 public:
  explicit Savepoint(sqlite3* db);
  Savepoint(const Savepoint&) = delete;
  Savepoint& operator=(const Savepoint&) = delete;
  ~Savepoint();
  void release();

 private:
  sqlite3* db_;
  bool open_ = true;
};

// RAII BEGIN IMMEDIATE ... COMMIT (the write lock taken up front, waiting up to the busy
// timeout for it); ROLLBACK when destroyed before commit().
class Transaction {
 public:
  explicit Transaction(sqlite3* db);
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  ~Transaction();
  void commit();

 private:
  sqlite3* db_;
  bool open_ = true;
};

}  // namespace testbed::db
