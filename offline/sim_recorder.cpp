#include "offline/sim_recorder.h"

#include <chrono>

#include "common/build_info.h"
#include "scenario/config_json.h"

namespace testbed::offline {
namespace {

double unix_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

}  // namespace

SimRecorder::SimRecorder(const std::string& db_path, const scenario::Scenario& sc,
                         const std::string& text)
    : sc_(sc) {
  db::ExperimentRecord e;
  e.name = sc.name;
  e.kind = "offline";
  e.status = "running";
  e.scenario = text;
  e.software_version = kSoftwareVersion;
  e.git_commit = kGitCommit;
  e.created = e.started = unix_now();
  e.duration = sc.duration;
  {
    db::Store store = db::Store::open(db_path);
    id_ = store.create_experiment(e);
  }
  // Offline nothing is real-time: the simulator waits for the writer rather than drop.
  writer_ = std::make_unique<db::Writer>(db_path, db::WriterOptions{.wait_when_full = true});
  for (const scenario::AgentSpec& a : sc.agents) {
    db::AgentRecord r;
    r.experiment = id_;
    r.agent = a.id;
    r.plant = "offline";
    r.robot = a.robot;
    r.params = scenario::to_json(a.params).dump();
    r.leader = a.leader;
    r.lx_off = a.follower.lx_off;
    r.ly_off = a.follower.ly_off;
    r.ly_comp = control::to_string(a.follower.ly_comp);
    r.gains = scenario::to_json(a.follower.gains).dump();
    writer_->push(std::move(r));
  }
}

SimRecorder::~SimRecorder() = default;

void SimRecorder::add(const sim::AgentTick& k, const control::ReferenceSample& ref) {
  if (k.t != last_ref_t_) {
    last_ref_t_ = k.t;
    ++tick_;
    const auto li = control::leader_from_reference(ref);
    writer_->push(db::ReferenceRecord{id_, tick_, k.t, ref.p.x(), ref.p.y(), ref.dp.x(), ref.dp.y(),
                                      ref.ddp.x(), ref.ddp.y(), li.vd, li.omegad});
  }
  db::SampleRecord s;
  s.experiment = id_;
  s.agent = sc_.agents[k.agent].id;
  s.t = k.t;
  s.seq = tick_;
  s.x = k.used.x, s.y = k.used.y, s.theta = k.used.theta, s.v = k.state.v, s.omega = k.state.omega;
  s.ex = k.out.e.x(), s.ey = k.out.e.y();
  s.u1 = k.out.u.u1, s.u2 = k.out.u.u2, s.tau_r = k.out.tau.right, s.tau_l = k.out.tau.left;
  s.true_x = k.state.x, s.true_y = k.state.y, s.true_theta = k.state.theta;
  s.mode = "running";
  writer_->push(std::move(s));
}

void SimRecorder::finish(const nlohmann::json& summary) {
  db::EventRecord ev;
  ev.experiment = id_;
  ev.t = sc_.duration;
  ev.wall = unix_now();
  ev.kind = "finished";
  ev.detail = summary.dump();
  writer_->push(std::move(ev));
  writer_->push(db::StatusUpdate{id_, "finished", 0, unix_now(), "duration"});
  writer_->flush();
  if (writer_->dropped() > 0 || writer_->errors() > 0)
    throw db::DbError("the store dropped " + std::to_string(writer_->dropped()) + " and refused " +
                      std::to_string(writer_->errors()) + " records: " + writer_->last_error());
  writer_.reset();
}

}  // namespace testbed::offline
