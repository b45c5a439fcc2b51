// The core's commands (the API's create, start, stop): each checks what the experiment's
// state allows and returns a CommandStatus with the body the API answers (server/api.*
// maps the status to HTTP). Part of ExperimentController.
#include <nlohmann/json.hpp>

#include "server/experiment_controller.h"

namespace testbed::server {

using nlohmann::json;

namespace {
CommandResult refuse(CommandStatus s, const std::string& message) {
  return {s, {{"error", message}}};
}
std::string busy(int id) {
  return "experiment " + std::to_string(id) + " is running; stop it first";
}
}  // namespace

const char* to_string(CommandStatus s) {
  switch (s) {
    case CommandStatus::kOk:
      return "ok";
    case CommandStatus::kCreated:
      return "created";
    case CommandStatus::kInvalid:
      return "invalid";
    case CommandStatus::kNoSuchExperiment:
      return "no_such_experiment";
    case CommandStatus::kBusy:
      return "busy";
    case CommandStatus::kFinished:
      return "finished";
    case CommandStatus::kRefusedByDaemon:
      return "refused_by_daemon";
    case CommandStatus::kWaitingForDaemons:
      return "waiting_for_daemons";
    case CommandStatus::kNeedsSimulatedPlants:
      return "needs_simulated_plants";
    case CommandStatus::kStoreNotRecording:
      return "store_not_recording";
    case CommandStatus::kStoreFailed:
      return "store_failed";
    case CommandStatus::kStoreError:
      return "store_error";
  }
  return "?";
}

CommandResult ExperimentController::can_create() const {
  const Experiment* e = find(active_id_);
  if (e && e->status() == ExperimentStatus::kRunning)
    return refuse(CommandStatus::kBusy, busy(e->id()));
  return {CommandStatus::kOk, {}};
}

Commanded ExperimentController::add_experiment(std::int64_t now, int id, scenario::Scenario sc,
                                               bool auto_start) {
  auto e = std::make_unique<Experiment>(id, std::move(sc), cfg_.time_scale, auto_start,
                                        cfg_.wall_clock());
  Experiment& ex = *e;
  experiments_[id] = std::move(e);
  event(now, &ex, "", "created", {{"name", ex.scenario().name}, {"agents", ex.agents().size()}});
  // One started while the catalog recorded this one: it waits as an older created one
  // (starting it takes the daemons back).
  if (running() == nullptr) {
    active_id_ = id;
    bind_and_assign(now, ex);
  }
  return {{CommandStatus::kCreated, {{"id", id}}}, take()};
}

Commanded ExperimentController::start_experiment(std::int64_t now, int id) {
  CommandResult r = start(now, id);
  return {std::move(r), take()};
}

CommandResult ExperimentController::start(std::int64_t now, int id) {
  Experiment* e = find(id);
  if (!e) return refuse(CommandStatus::kNoSuchExperiment, "no experiment " + std::to_string(id));
  if (e->status() == ExperimentStatus::kRunning) return {CommandStatus::kOk, e->to_json(now)};
  if (e->finished())
    return refuse(CommandStatus::kFinished, "experiment " + std::to_string(id) + " is " +
                                                to_string(e->status()) +
                                                "; create a new one to run it again");
  if (Experiment* r = running(); r && r != e) return refuse(CommandStatus::kBusy, busy(r->id()));
  if (!store_policy_.recording()) {
    const std::optional<db::StoreHealth> h = recorder_.health();
    return {CommandStatus::kStoreNotRecording,
            {{"error", "the store cannot record: " + (h ? h->error : std::string())},
             {"store", store_json()}}};
  }
  if (active_id_ != id) {  // an older created experiment: take the daemons back
    active_id_ = id;
    for (auto& a : e->agents()) a.unbind();
    bind_and_assign(now, *e);
  }
  for (const auto& a : e->agents())
    if (a.refused())
      return {CommandStatus::kRefusedByDaemon,
              {{"error", a.id + "'s daemon " + a.refusal() +
                             "; create the experiment again with values it takes"},
               {"refused", a.id},
               {"reason", a.refusal()}}};
  if (!e->all_assigned()) {
    std::string names;
    for (const auto& w : e->waiting_for()) names += (names.empty() ? "" : ", ") + w;
    return {CommandStatus::kWaitingForDaemons,
            {{"error", "waiting for robot daemons: " + names}, {"waiting_for", e->waiting_for()}}};
  }
  if (e->time_scale() != 1.0)
    for (const auto& a : e->agents())
      if (const RobotLink* l = registry_.by_id(a.robot_id());
          l && l->plant == protocol::PlantKind::kHardware)
        return refuse(CommandStatus::kNeedsSimulatedPlants,
                      "time scale " + std::to_string(e->time_scale()) +
                          " needs simulated plants, and " + a.id + " is hardware");
  begin(now, *e);
  return {CommandStatus::kOk, e->to_json(now)};
}

Commanded ExperimentController::stop_experiment(std::int64_t now, int id) {
  Experiment* e = find(id);
  if (!e)
    return {refuse(CommandStatus::kNoSuchExperiment, "no experiment " + std::to_string(id)), {}};
  if (e->finished())
    return {refuse(CommandStatus::kFinished,
                   "experiment " + std::to_string(id) + " is already " + to_string(e->status())),
            {}};
  end(now, *e, ExperimentStatus::kStopped, "request");
  CommandResult r{CommandStatus::kOk, e->to_json(now)};
  return {std::move(r), take()};
}

Outputs ExperimentController::stop_all(std::int64_t now) {
  for (auto& [id, e] : experiments_)
    if (!e->finished()) end(now, *e, ExperimentStatus::kStopped, "server shutdown");
  return take();
}

}  // namespace testbed::server
