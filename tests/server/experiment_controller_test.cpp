// Tests server/experiment_controller.* on a fake clock (tests/server/controller_fixture.h):
// the experiment lifecycle from create to its end, assignment and its refusal, start while
// waiting, stop, the reference stream's deadlines, the leader relay, and a daemon
// rejoining mid-run. Every input is a protocol message or a command at a time.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "tests/server/controller_fixture.h"

namespace testbed::server::test {
namespace {

using protocol::Mode;

TEST_F(Core, AnExperimentGoesFromCreatedToRunningToFinished) {
  Daemon& a1 = join("a1");
  const int id = create();
  EXPECT_EQ(core_.experiment(now_, id).body["status"], "created");
  EXPECT_EQ(core_.experiment(now_, id).body["created"], iso8601(1.7e9));  // the core's wall clock
  ASSERT_EQ(events("created").size(), 1u);
  EXPECT_EQ(events("created")[0]["t_wall"], 1.7e9);
  // a1 is bound and assigned at once; a2's daemon is not here yet.
  ASSERT_EQ(count<protocol::Assign>(a1), 1u);
  const protocol::Assign as1 = sent_.to<protocol::Assign>(a1.endpoint)[0].second;
  EXPECT_EQ(as1.experiment, static_cast<std::uint32_t>(id));
  EXPECT_EQ(as1.leader_name.str(), "reference");
  EXPECT_EQ(as1.leader_is_robot, 0);
  Daemon& a2 = join("a2");
  run_for(50 * kMs);  // the tick binds a2 and assigns it: its leader a1 is bound
  ASSERT_EQ(count<protocol::Assign>(a2), 1u);
  const protocol::Assign as2 = sent_.to<protocol::Assign>(a2.endpoint)[0].second;
  EXPECT_EQ(as2.leader_is_robot, 1);
  EXPECT_EQ(as2.leader_id, a1.id);
  EXPECT_EQ(as2.leader_name.str(), "a1");
  EXPECT_EQ(as2.lx_off, 0.5);
  ack<protocol::Assign>(a1);
  ack<protocol::Assign>(a2);
  EXPECT_EQ(events("assigned").size(), 2u);
  // Before its start an experiment records nothing but what keeps it from starting.
  EXPECT_TRUE(recorder_.of<db::EventRecord>().empty());

  const std::int64_t started_at = now_;
  const CommandResult r = start(id);
  ASSERT_EQ(r.status, CommandStatus::kOk) << r.body;
  EXPECT_EQ(r.body["status"], "running");
  for (Daemon* d : {&a1, &a2}) {
    ASSERT_EQ(count<protocol::Start>(*d), 1u);
    EXPECT_EQ(sent_.to<protocol::Start>(d->endpoint)[0].second.start_time_ns,
              started_at + kStartLeadNs);
  }
  EXPECT_EQ(core_.next_stream_ns(), started_at + kStartLeadNs);
  ASSERT_EQ(recorder_.of<db::StatusUpdate>().size(), 1u);
  EXPECT_EQ(recorder_.of<db::StatusUpdate>()[0].status, "running");
  EXPECT_EQ(recorder_.of<db::AgentRecord>().size(), 2u);
  EXPECT_EQ(events("started").size(), 1u);

  // REFERENCE to a1 only (a2 follows a1): 50 Hz from t0.
  run_for(kStartLeadNs + kS);
  const auto refs = sent_.to<protocol::Reference>(a1.endpoint);
  EXPECT_EQ(refs.size(), 51u);
  EXPECT_EQ(refs.front().second.t, 0.0);
  EXPECT_EQ(count<protocol::Reference>(a2), 0u);
  EXPECT_EQ(recorder_.of<db::ReferenceRecord>().size(), 51u);

  // a1's STATE is relayed to a2 at once, and recorded as a sample.
  feed(a1, state(id, Mode::kRunning, 1.0));
  const auto relayed = sent_.to<protocol::LeaderState>(a2.endpoint);
  ASSERT_EQ(relayed.size(), 1u);
  EXPECT_EQ(relayed[0].second.leader_id, a1.id);
  EXPECT_EQ(relayed[0].second.t, 1.0);
  EXPECT_EQ(recorder_.of<db::SampleRecord>().size(), 1u);
  EXPECT_EQ(events("mode").size(), 1u);

  // At its duration (2 s) it finishes: STOP to both, the end recorded.
  run_for(kS + 10 * kMs);
  EXPECT_EQ(core_.experiment(now_, id).body["status"], "finished");
  EXPECT_EQ(core_.next_stream_ns(), 0);
  EXPECT_EQ(count<protocol::Stop>(a1), 1u);
  EXPECT_EQ(count<protocol::Stop>(a2), 1u);
  ASSERT_EQ(events("finished").size(), 1u);
  EXPECT_EQ(events("finished")[0]["detail"]["reason"], "duration");
  EXPECT_EQ(events("link").size(), 2u);
  EXPECT_EQ(recorder_.of<db::StatusUpdate>().back().status, "finished");
  // Finished is final.
  EXPECT_EQ(start(id).status, CommandStatus::kFinished);
  EXPECT_EQ(stop(id).status, CommandStatus::kFinished);
}

TEST_F(Core, StartWhileWaitingForDaemonsNamesThem) {
  join("a1");
  const int id = create();
  const CommandResult r = start(id);
  EXPECT_EQ(r.status, CommandStatus::kWaitingForDaemons);
  EXPECT_EQ(r.body["waiting_for"], json({"a1", "a2"}));  // a1 sent, not ACKed yet
  EXPECT_EQ(r.body["error"], "waiting for robot daemons: a1, a2");
  EXPECT_EQ(core_.next_stream_ns(), 0);
  EXPECT_EQ(start(id + 1).status, CommandStatus::kNoSuchExperiment);
}

TEST_F(Core, AutoStartBeginsOnceEveryAgentIsAssigned) {
  Daemon& a1 = join("a1");
  Daemon& a2 = join("a2");
  const int id = create(two_agents(), true);
  ack<protocol::Assign>(a1);
  run_for(100 * kMs);
  EXPECT_EQ(core_.experiment(now_, id).body["status"], "created");
  ack<protocol::Assign>(a2);
  run_for(50 * kMs);
  EXPECT_EQ(core_.experiment(now_, id).body["status"], "running");
  EXPECT_EQ(count<protocol::Start>(a1), 1u);
}

TEST_F(Core, AnAssignIsResentUntilItsAck) {
  Daemon& a1 = join("a1");
  create();
  run_for(350 * kMs);  // sent at 0, resent at 100, 200, 300 ms
  EXPECT_EQ(count<protocol::Assign>(a1), 4u);
  ack<protocol::Assign>(a1);
  run_for(kS);
  EXPECT_EQ(count<protocol::Assign>(a1), 4u);
  EXPECT_EQ(events("assigned").size(), 1u);
}

// The core numbers the server's datagrams itself, as the socket's channel did: 1, 2, 3 ...
// over every kind (WELCOME, PONG, ASSIGN, ESTOP, ESTOP_REPORT), a resend under a new number
// that an ACK of the first send still completes.
TEST_F(Core, NumbersEveryDatagramInOneSequenceAndEachResendAnew) {
  Daemon& a1 = join("a1");             // WELCOME
  const int id = create();             // ASSIGN
  run_for(ReliableSender::kResendNs);  // PINGs answered (PONG), the ASSIGN resent
  const auto assigns = sent_.to<protocol::Assign>(a1.endpoint);
  ASSERT_EQ(assigns.size(), 2u);
  EXPECT_GT(assigns[1].first, assigns[0].first);  // the resend numbered anew
  EXPECT_EQ(assigns[1].second.experiment, assigns[0].second.experiment);
  feed(a1, protocol::Ack{protocol::MsgType::kAssign, assigns[0].first, protocol::AckStatus::kOk});
  EXPECT_EQ(core_.experiment(now_, id).body["agents"][0]["assigned"], true);
  Daemon op = daemon("operator");
  feed(op, protocol::Estop{}, protocol::kOperatorId);  // ESTOP to a1, ESTOP_REPORT to op
  ASSERT_FALSE(sent_.sent.empty());
  std::set<std::size_t> kinds;
  for (std::size_t i = 0; i < sent_.sent.size(); ++i) {
    EXPECT_EQ(sent_.sent[i].seq, i + 1) << "datagram " << i;
    kinds.insert(sent_.sent[i].msg.index());
  }
  for (const protocol::Message& m :
       {protocol::Message(protocol::Welcome{}), protocol::Message(protocol::Pong{}),
        protocol::Message(protocol::Assign{}), protocol::Message(protocol::Estop{}),
        protocol::Message(protocol::EstopReport{})})
    EXPECT_TRUE(kinds.count(m.index())) << "a kind never sent: " << m.index();
}

TEST_F(Core, AnAssignNeverAnsweredGivesUpAndIsSentAfresh) {
  Daemon& a1 = join("a1");
  const int id = create();
  run_for(3200 * kMs);  // its link kept alive (PINGs) meanwhile
  const auto sent = sent_.to<protocol::Assign>(a1.endpoint);
  ASSERT_GT(sent.size(), static_cast<std::size_t>(ReliableSender::kMaxTries));
  EXPECT_TRUE(events("assigned").empty());
  EXPECT_TRUE(events("refused").empty());  // no answer is not a refusal
  EXPECT_EQ(core_.experiment(now_, id).body["agents"][0]["assigned"], false);
  // The ASSIGN sent after the give-up is a new command: its ACK assigns.
  ack<protocol::Assign>(a1);
  EXPECT_EQ(events("assigned").size(), 1u);
  EXPECT_GT(count<protocol::Pong>(a1), 30u);
}

TEST_F(Core, ARefusalIsRecordedAndKeepsTheExperimentFromStarting) {
  Daemon& a1 = join("a1");
  join("a2");
  const int id = create();
  ack<protocol::Assign>(a1, protocol::AckStatus::kBadTimeouts);
  const std::string why = "refused: hold_timeout or stop_timeout out of range";
  ASSERT_EQ(events("refused").size(), 1u);
  EXPECT_EQ(events("refused")[0]["detail"]["reason"], why);
  ASSERT_EQ(recorder_.of<db::EventRecord>().size(), 1u);  // recorded although not started
  EXPECT_EQ(recorder_.of<db::EventRecord>()[0].kind, "refused");
  const json agent = core_.experiment(now_, id).body["agents"][0];
  EXPECT_EQ(agent["refused"], true);
  EXPECT_EQ(agent["refusal"], why);
  run_for(kS);
  EXPECT_EQ(count<protocol::Assign>(a1), 1u);  // not sent again
  const CommandResult r = start(id);
  EXPECT_EQ(r.status, CommandStatus::kRefusedByDaemon);
  EXPECT_EQ(r.body["refused"], "a1");
  EXPECT_EQ(r.body["reason"], why);
}

TEST_F(Core, StopEndsARunWithAControlledStop) {
  const int id = running();
  EXPECT_EQ(core_.can_create().status, CommandStatus::kBusy);
  run_for(kS);
  const CommandResult r = stop(id);
  ASSERT_EQ(r.status, CommandStatus::kOk);
  EXPECT_EQ(r.body["status"], "stopped");
  EXPECT_EQ(r.body["stop_reason"], "request");
  EXPECT_EQ(count<protocol::Stop>(daemons_["a1"]), 1u);
  EXPECT_EQ(count<protocol::Stop>(daemons_["a2"]), 1u);
  EXPECT_EQ(core_.next_stream_ns(), 0);
  EXPECT_EQ(recorder_.of<db::StatusUpdate>().back().status, "stopped");
  EXPECT_EQ(recorder_.of<db::StatusUpdate>().back().stop_reason, "request");
  // STOP is resent until ACKed, and then the core is idle.
  run_for(250 * kMs);
  EXPECT_EQ(count<protocol::Stop>(daemons_["a1"]), 3u);
  EXPECT_FALSE(core_.idle());
  ack<protocol::Stop>(daemons_["a1"]);
  ack<protocol::Stop>(daemons_["a2"]);
  EXPECT_TRUE(core_.idle());
  EXPECT_TRUE(core_.can_create().ok());
}

TEST_F(Core, TheStreamKeepsAbsoluteDeadlines) {
  const int id = running();
  const std::int64_t t0 = core_.next_stream_ns();
  const std::int64_t period = 20 * kMs;  // 50 Hz
  stream(t0);
  EXPECT_EQ(core_.next_stream_ns(), t0 + period);
  // Called 7 ms late, the next deadline stays on the grid: no drift.
  stream(t0 + period + 7 * kMs);
  EXPECT_EQ(core_.next_stream_ns(), t0 + 2 * period);
  // A stall of 3.5 periods skips the deadlines it missed.
  stream(t0 + 2 * period + 70 * kMs);
  EXPECT_EQ(core_.next_stream_ns(), t0 + 6 * period);
  const auto refs = sent_.to<protocol::Reference>(daemons_["a1"].endpoint);
  ASSERT_EQ(refs.size(), 3u);
  EXPECT_NEAR(refs[1].second.t, 0.027, 1e-9);  // the time it was sent, in experiment time
  EXPECT_EQ(refs[0].second.experiment, static_cast<std::uint32_t>(id));
}

TEST_F(Core, ADaemonRejoiningMidRunIsAssignedFromWhereItWasAndStartedAgain) {
  const int id = running();
  Daemon& a2 = daemons_["a2"];
  run_for(kStartLeadNs + 500 * kMs);
  protocol::State s = state(id, Mode::kRunning, 0.5);
  s.x = 2.5, s.y = -1.0, s.theta = 0.3;
  feed(a2, s);
  silent_.insert("a2");
  // The daemon restarts: a new process (another secret) at another endpoint, the old
  // socket closed (the probe finds it gone).
  const std::uint32_t old_id = a2.id;
  const udp::endpoint old_endpoint = a2.endpoint;
  a2.endpoint.port(a2.endpoint.port() + 1000);
  a2.secret[1] = 99;
  a2.seq = 0;
  EXPECT_EQ(hello(a2), 0u);  // no WELCOME until the old daemon is proved gone
  ASSERT_TRUE(probe_.has_value());
  EXPECT_EQ(probe_->old, old_endpoint);
  const ProbeRequest probe = *probe_;
  probe_result(probe, OldDaemon::kGone);
  ASSERT_EQ(count<protocol::Welcome>(a2), 1u);
  a2.id = sent_.to<protocol::Welcome>(a2.endpoint)[0].second.robot_id;
  EXPECT_EQ(a2.id, old_id);  // the name keeps its id
  ASSERT_EQ(events("rejoined").size(), 1u);
  EXPECT_EQ(events("rejoined")[0]["detail"]["restarted"], true);
  run_for(50 * kMs);
  const auto assigns = sent_.to<protocol::Assign>(a2.endpoint);
  ASSERT_EQ(assigns.size(), 1u);
  EXPECT_EQ(assigns[0].second.start_x, 2.5);  // from where it was last seen
  EXPECT_EQ(assigns[0].second.start_y, -1.0);
  EXPECT_EQ(assigns[0].second.start_theta, 0.3);
  ack<protocol::Assign>(a2);
  silent_.erase("a2");
  const auto starts = sent_.to<protocol::Start>(a2.endpoint);
  ASSERT_EQ(starts.size(), 1u);  // at once, with the experiment's own t0
  EXPECT_EQ(starts[0].second.start_time_ns,
            sent_.to<protocol::Start>(daemons_["a1"].endpoint)[0].second.start_time_ns);
  EXPECT_EQ(core_.experiment(now_, id).body["status"], "running");
}

TEST_F(Core, AnotherProcessCannotTakeANameWhileItsHolderIsAlive) {
  Daemon& a1 = join("a1");
  Daemon intruder = a1;
  intruder.endpoint.port(50000);
  intruder.secret[5] = 7;
  EXPECT_EQ(hello(intruder), 0u);
  ASSERT_TRUE(probe_.has_value());
  const ProbeRequest probe = *probe_;
  EXPECT_EQ(hello(intruder), 0u);  // one probe per name at a time
  EXPECT_FALSE(probe_.has_value());
  probe_result(probe, OldDaemon::kAlive);
  const auto w = sent_.to<protocol::Welcome>(intruder.endpoint);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].second.status, protocol::WelcomeStatus::kNameInUse);
  EXPECT_EQ(events("hello_refused").size(), 1u);
}

TEST_F(Core, DatagramsFromUnknownSendersAreRejected) {
  Daemon& a1 = join("a1");
  Daemon stranger = daemon("x");
  feed(stranger, protocol::Ping{1}, a1.id);  // a1's id from another endpoint
  const std::uint8_t junk[3] = {1, 2, 3};
  datagram(a1.endpoint, junk);
  EXPECT_EQ(core_.rejected_datagrams(), 2u);
  EXPECT_EQ(count<protocol::Pong>(stranger), 0u);
}

TEST_F(Core, AStoreThatFailsStopsTheRunAndNoneStartsUntilItRecords) {
  const int id = running();
  recorder_.store->ok = false;
  recorder_.store->error = "disk full";
  run_for(50 * kMs);
  EXPECT_EQ(events("store_failed").size(), 1u);
  EXPECT_EQ(core_.experiment(now_, id).body["stop_reason"], "store failed: disk full");
  Daemon& a1 = daemons_["a1"];
  Daemon& a2 = daemons_["a2"];
  const int next = create();
  ack<protocol::Assign>(a1);
  ack<protocol::Assign>(a2);
  EXPECT_EQ(start(next).status, CommandStatus::kStoreNotRecording);
  recorder_.store = db::StoreHealth{};
  run_for(50 * kMs);
  EXPECT_EQ(events("store_recovered").size(), 1u);
  EXPECT_EQ(start(next).status, CommandStatus::kOk);
}

TEST_F(Core, ARobotPastTheDivergenceBoundStopsTheRun) {
  const int id = running();
  run_for(kStartLeadNs + 100 * kMs);
  feed(daemons_["a2"], state(id, Mode::kRunning, 0.1, 6.0));  // |e| = 6 m > 5 m: above the bound
  EXPECT_TRUE(events("diverged").empty());
  feed(daemons_["a2"], state(id, Mode::kRunning, 0.12, 7.0));  // and growing: 7 > 1.1 × 6
  EXPECT_EQ(events("diverged").size(), 1u);
  EXPECT_EQ(core_.experiment(now_, id).body["stop_reason"], "diverged");
}

TEST_F(Core, TheSnapshotShowsEachRobotsLeaderAndThePointItFollows) {
  const int id = running();
  run_for(kStartLeadNs + kS);
  protocol::State s = state(id, Mode::kRunning, 1.0);
  s.x = 3.0, s.y = 4.0;
  feed(daemons_["a1"], s);
  const json snap = core_.snapshot(now_);
  EXPECT_EQ(snap["type"], "snapshot");
  EXPECT_EQ(snap["t_wall"], 1.7e9);
  EXPECT_EQ(snap["experiment"]["status"], "running");
  EXPECT_DOUBLE_EQ(snap["experiment"]["t"].get<double>(), 1.0);
  ASSERT_EQ(snap["robots"].size(), 2u);
  const json& r1 = snap["robots"][0];
  const json& r2 = snap["robots"][1];
  EXPECT_EQ(r1["name"], "a1");
  EXPECT_EQ(r1["leader"], "reference");
  // The circle's pd(1 s): 0.5 m/s along a turn of 0.1 rad/s from the origin.
  EXPECT_NEAR(r1["leader_point"][0].get<double>(), 5.0 * std::sin(0.1), 1e-9);
  EXPECT_NEAR(r1["leader_point"][1].get<double>(), 5.0 * (1 - std::cos(0.1)), 1e-9);
  EXPECT_EQ(r1["x"], 3.0);
  EXPECT_EQ(r2["leader"], "a1");
  EXPECT_EQ(r2["leader_point"], json({3.0, 4.0}));  // its leader's newest pose
  EXPECT_TRUE(r2["x"].is_null());                   // no STATE of its own yet
  EXPECT_EQ(snap["store"]["ok"], true);
}

}  // namespace
}  // namespace testbed::server::test
