// What the server does when its experiment store fails (docs/database.md, "Faults"): an
// experiment the store cannot record is worthless, so the running one is stopped with
// its controlled stop, and none starts until the store writes again; a store file that
// vanished and was re-created (db::Writer) is said, and the run goes on. No clock, no IO:
// the hub passes the writer's health in and acts on the reaction.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>

#include "db/writer.h"

namespace testbed::server {

struct StoreReaction {
  bool failed = false;     // the store just failed: an event, and stop the running experiment
  bool recovered = false;  // it writes again: an event
  bool recreated = false;  // its file was re-created after it vanished: an event
};

class StorePolicy {
 public:
  // The writer's health now (db::Writer::health()), every housekeeping tick.
  StoreReaction update(const db::StoreHealth& health);
  // Whether an experiment may start: the store records.
  bool recording() const { return ok_; }

 private:
  bool ok_ = true;
  std::uint64_t recreated_ = 0;
};

// The store's health as the API shows it (GET /api/store, "store" in GET
// /api/experiments/N and in the WebSocket snapshot): {"ok", "disk_full", "error",
// "failed_since", "failures", "lost_samples", "recreated", "incident", "incident_at"}.
nlohmann::json store_health_json(const db::StoreHealth& health);

}  // namespace testbed::server
