// Records an offline run in the experiment store (testbed-sim --db), the same way the
// server records a live one, so live and offline runs are compared with the same tools.
// Nothing is dropped: when the writer's queue is full, add() waits for it.
#pragma once

#include <memory>
#include <string>

#include "db/store.h"
#include "db/writer.h"
#include "sim/simulator.h"

namespace testbed::offline {

class SimRecorder {
 public:
  // Creates the experiment (kind offline, status running). Throws db::DbError.
  SimRecorder(const std::string& db_path, const scenario::Scenario& scenario,
              const std::string& scenario_text);
  ~SimRecorder();
  void add(const sim::AgentTick& tick, const control::ReferenceSample& reference);
  // Marks it finished (with the summary as an event) and commits everything.
  void finish(const nlohmann::json& summary);
  std::int64_t id() const { return id_; }

 private:
  const scenario::Scenario& sc_;
  std::int64_t id_ = 0;
  std::unique_ptr<db::Writer> writer_;
  double last_ref_t_ = -1;
  std::int64_t tick_ = 0;
};

}  // namespace testbed::offline
