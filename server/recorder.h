// Where the server's core records experiments: the store's writer thread (db::Writer) in
// testbed-server, a list in the tests. record() never blocks on the disk.
#pragma once

#include <optional>

#include "db/writer.h"

namespace testbed::server {

class Recorder {
 public:
  virtual ~Recorder() = default;
  virtual void record(db::Record r) = 0;
  // The store's health (server/store_policy.h), or nullopt when nothing is recorded.
  virtual std::optional<db::StoreHealth> health() const = 0;
};

// Records nothing: a server without a store.
class NullRecorder final : public Recorder {
 public:
  void record(db::Record) override {}
  std::optional<db::StoreHealth> health() const override { return std::nullopt; }
};

// The store's writer thread.
class DbRecorder final : public Recorder {
 public:
  explicit DbRecorder(db::Writer& writer) : writer_(writer) {}
  void record(db::Record r) override { writer_.push(std::move(r)); }
  std::optional<db::StoreHealth> health() const override { return writer_.health(); }

 private:
  db::Writer& writer_;
};

}  // namespace testbed::server
