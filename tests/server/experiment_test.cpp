// Tests server/experiment.*: agents from a scenario, assignment bookkeeping, experiment
// time before, during and after a run, statuses, to_json, and the ISO 8601 formatting.
#include "server/experiment.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>

namespace testbed::server {
namespace {

using nlohmann::json;

const std::string kScenario = std::string(TESTBED_SOURCE_DIR) + "/scenarios/circle_pentagon.json";
constexpr std::int64_t kS = 1'000'000'000;  // one second [ns]

scenario::Scenario circle_pentagon() {
  std::ifstream in(kScenario);
  EXPECT_TRUE(in) << kScenario;
  std::stringstream text;
  text << in.rdbuf();
  return scenario::parse_scenario(json::parse(text.str()), kScenario);
}

Experiment make(double time_scale = 1, bool auto_start = false) {
  return Experiment(3, circle_pentagon(), time_scale, auto_start);
}

TEST(Experiment, AgentsComeFromTheScenarioInFileOrder) {
  Experiment e = make();
  EXPECT_EQ(e.id(), 3);
  EXPECT_EQ(e.scenario().name, "circle-pentagon");
  ASSERT_EQ(e.agents().size(), 4u);
  const char* ids[] = {"a1", "a2", "a3", "a4"};
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(e.agents()[i].id, ids[i]);
    EXPECT_EQ(e.agents()[i].robot_id(), 0u);
    EXPECT_EQ(e.agents()[i].assignment(), Assignment::kUnbound);
    EXPECT_EQ(e.agents()[i].route(), Route::kLeader);
  }
  EXPECT_EQ(e.agent("a3"), &e.agents()[2]);
  EXPECT_EQ(e.agent("a9"), nullptr);
  EXPECT_EQ(e.status(), ExperimentStatus::kCreated);
  EXPECT_FALSE(e.finished());
  EXPECT_FALSE(e.auto_start());
  EXPECT_TRUE(make(1, true).auto_start());
  // The reference is the scenario's circle, from the origin.
  const control::ReferenceSample s = e.reference().sample(0);
  EXPECT_EQ(s.p.x(), 0.0);
  EXPECT_EQ(s.p.y(), 0.0);
  EXPECT_NEAR(s.dp.x(), 0.5, 1e-12);
}

TEST(Experiment, AgentOfRobotFindsOnlyBoundRobots) {
  Experiment e = make();
  EXPECT_EQ(e.agent_of_robot(0), nullptr);  // unbound agents all have robot_id 0
  e.agent("a2")->bind(11);
  e.agent("a4")->bind(12);
  EXPECT_EQ(e.agent_of_robot(11), e.agent("a2"));
  EXPECT_EQ(e.agent_of_robot(12), e.agent("a4"));
  EXPECT_EQ(e.agent_of_robot(13), nullptr);
  EXPECT_EQ(e.agent_of_robot(0), nullptr);
}

TEST(Experiment, AllAssignedAndWaitingFor) {
  Experiment e = make();
  EXPECT_FALSE(e.all_assigned());
  EXPECT_EQ(e.waiting_for(), (std::vector<std::string>{"a1", "a2", "a3", "a4"}));
  auto assign = [&](const char* id, bool ok) {
    ExperimentAgent& a = *e.agent(id);
    a.bind(7);
    a.assign_sent();
    ok ? a.assign_acked() : a.assign_refused("refused: bad gains");
  };
  assign("a1", true);
  assign("a3", true);
  EXPECT_FALSE(e.all_assigned());
  EXPECT_EQ(e.waiting_for(), (std::vector<std::string>{"a2", "a4"}));
  assign("a4", false);  // refused is not assigned
  EXPECT_EQ(e.waiting_for(), (std::vector<std::string>{"a2", "a4"}));
  assign("a2", true);
  EXPECT_EQ(e.waiting_for(), (std::vector<std::string>{"a4"}));
  EXPECT_FALSE(e.all_assigned());
  // A refusal stays: the experiment must be created again with values the daemon takes.
  e.agent("a4")->unbind();
  e.agent("a4")->bind(8);
  EXPECT_TRUE(e.agent("a4")->refused());
  EXPECT_EQ(e.agent("a4")->refusal(), "refused: bad gains");
}

TEST(ExperimentAgent, AssignmentTransitions) {
  ExperimentAgent a("a1");
  EXPECT_EQ(a.assignment(), Assignment::kUnbound);
  a.assign_sent();  // nothing to send while unbound
  EXPECT_EQ(a.assignment(), Assignment::kUnbound);
  a.bind(5);
  EXPECT_EQ(a.robot_id(), 5u);
  EXPECT_TRUE(a.needs_assign());
  a.assign_acked();  // no ACK of an ASSIGN not sent
  EXPECT_EQ(a.assignment(), Assignment::kBound);
  a.assign_sent();
  EXPECT_EQ(a.assignment(), Assignment::kSending);
  a.assign_unanswered();  // gave up: sent again
  EXPECT_EQ(a.assignment(), Assignment::kBound);
  a.assign_sent();
  a.assign_acked();
  EXPECT_TRUE(a.assigned());
  a.bind(5);  // the same daemon: nothing changes
  EXPECT_TRUE(a.assigned());
  a.daemon_restarted();
  EXPECT_EQ(a.assignment(), Assignment::kBound);
  a.assign_sent();
  a.assign_refused("refused: bad gains");
  EXPECT_TRUE(a.refused());
  a.daemon_restarted();  // a refusal stays
  EXPECT_TRUE(a.refused());
  a.unbind();
  EXPECT_EQ(a.robot_id(), 0u);
  EXPECT_TRUE(a.refused());
}

TEST(ExperimentAgent, RouteTransitions) {
  ExperimentAgent a("a2");
  EXPECT_EQ(a.route(), Route::kLeader);
  a.switch_ended();  // no switch under way
  EXPECT_EQ(a.route(), Route::kLeader);
  a.follow_reference();
  EXPECT_TRUE(a.on_reference());
  EXPECT_FALSE(a.switching());
  a.switch_sent();
  EXPECT_EQ(a.route(), Route::kToReference);
  EXPECT_TRUE(a.on_reference());
  EXPECT_TRUE(a.switching());
  a.switch_ended();
  EXPECT_EQ(a.route(), Route::kReference);
  a.follow_leader();
  a.switch_sent();
  EXPECT_EQ(a.route(), Route::kToLeader);
  EXPECT_FALSE(a.on_reference());
  a.daemon_restarted();  // the switch is dropped; its target stays
  EXPECT_EQ(a.route(), Route::kLeader);
}

TEST(Experiment, StreamsAndRelaysFollowTheRoute) {
  Experiment e = make();     // a1 follows the reference, a3 follows a1
  const std::size_t a2 = 2;  // a3
  ASSERT_EQ(e.leader_index(0), std::nullopt);
  ASSERT_EQ(e.leader_index(a2), std::optional<std::size_t>(0));
  ASSERT_EQ(e.leader_index(3), std::optional<std::size_t>(1));
  EXPECT_TRUE(e.streams_reference(0));
  EXPECT_FALSE(e.relays_leader(0));
  EXPECT_FALSE(e.streams_reference(a2));
  EXPECT_TRUE(e.relays_leader(a2));
  ExperimentAgent& a = e.agents()[a2];
  EXPECT_EQ(a.id, "a3");
  a.follow_reference();
  a.switch_sent();  // both until the ACK
  EXPECT_TRUE(e.streams_reference(a2));
  EXPECT_TRUE(e.relays_leader(a2));
  a.switch_ended();
  EXPECT_TRUE(e.streams_reference(a2));
  EXPECT_FALSE(e.relays_leader(a2));
}

TEST(Experiment, TimeIsZeroBeforeStart) {
  const Experiment e = make();
  EXPECT_EQ(e.time_at(0), 0.0);
  EXPECT_EQ(e.time_at(123 * kS), 0.0);
}

TEST(Experiment, TimeRunsFromTheStartAtTheTimeScale) {
  Experiment e = make(2.0);
  const std::int64_t t0 = 50 * kS;
  e.mark_started(t0);
  EXPECT_EQ(e.status(), ExperimentStatus::kRunning);
  EXPECT_FALSE(e.finished());
  EXPECT_EQ(e.start_ns(), t0);
  EXPECT_EQ(e.time_at(t0 - kS / 10), 0.0);  // START is sent ahead of t = 0
  EXPECT_EQ(e.time_at(t0), 0.0);
  EXPECT_DOUBLE_EQ(e.time_at(t0 + 3 * kS), 6.0);
  EXPECT_DOUBLE_EQ(e.time_at(t0 + kS / 4), 0.5);

  Experiment real = make(1.0);
  real.mark_started(t0);
  EXPECT_DOUBLE_EQ(real.time_at(t0 + 12'345'000'000), 12.345);
}

TEST(Experiment, TimeAfterTheEndIsFrozenAndCappedAtTheDuration) {
  Experiment e = make(1.0);
  e.mark_started(10 * kS);
  e.mark_ended(ExperimentStatus::kFinished, "end", 10 * kS + 61 * kS);  // 1 s past its 60 s
  EXPECT_EQ(e.status(), ExperimentStatus::kFinished);
  EXPECT_TRUE(e.finished());
  EXPECT_EQ(e.stop_reason(), "end");
  EXPECT_EQ(e.time_at(10 * kS + 61 * kS), 60.0);
  EXPECT_EQ(e.time_at(1000 * kS), 60.0);

  Experiment early = make(4.0);
  early.mark_started(10 * kS);
  early.mark_ended(ExperimentStatus::kStopped, "user", 15 * kS);  // 5 s wall × 4
  EXPECT_DOUBLE_EQ(early.time_at(15 * kS), 20.0);
  EXPECT_DOUBLE_EQ(early.time_at(99 * kS), 20.0);

  Experiment never = make();
  never.mark_ended(ExperimentStatus::kAborted, "robot lost", 5 * kS);  // never started
  EXPECT_EQ(never.time_at(6 * kS), 0.0);
}

TEST(Experiment, StatusNamesAndFinished) {
  EXPECT_STREQ(to_string(ExperimentStatus::kCreated), "created");
  EXPECT_STREQ(to_string(ExperimentStatus::kRunning), "running");
  EXPECT_STREQ(to_string(ExperimentStatus::kFinished), "finished");
  EXPECT_STREQ(to_string(ExperimentStatus::kStopped), "stopped");
  EXPECT_STREQ(to_string(ExperimentStatus::kAborted), "aborted");
  for (const auto s : {ExperimentStatus::kFinished, ExperimentStatus::kStopped,
                       ExperimentStatus::kAborted}) {
    Experiment e = make();
    e.mark_started(kS);
    e.mark_ended(s, "why", 2 * kS);
    EXPECT_TRUE(e.finished()) << to_string(s);
    EXPECT_EQ(e.status(), s);
  }
}

bool iso_shaped(const std::string& s) {
  // YYYY-MM-DDTHH:MM:SS.mmmZ
  if (s.size() != 24) return false;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    const bool ok = i == 4 || i == 7    ? c == '-'
                    : i == 10           ? c == 'T'
                    : i == 13 || i == 16 ? c == ':'
                    : i == 19           ? c == '.'
                    : i == 23           ? c == 'Z'
                                        : (c >= '0' && c <= '9');
    if (!ok) return false;
  }
  return true;
}

TEST(Experiment, ToJsonBeforeStart) {
  Experiment e = make(2.0, true);
  ExperimentAgent& a2 = *e.agent("a2");
  a2.bind(5);
  a2.assign_sent();
  a2.assign_acked();
  ExperimentAgent& a3 = *e.agent("a3");
  a3.bind(6);
  a3.assign_sent();
  a3.assign_refused("refused: bad gains");
  const json j = e.to_json(77 * kS);
  EXPECT_EQ(j.at("id"), 3);
  EXPECT_EQ(j.at("name"), "circle-pentagon");
  EXPECT_EQ(j.at("status"), "created");
  EXPECT_EQ(j.at("stop_reason"), "");
  EXPECT_EQ(j.at("t"), 0.0);
  EXPECT_EQ(j.at("duration"), 60.0);
  EXPECT_EQ(j.at("time_scale"), 2.0);
  EXPECT_TRUE(iso_shaped(j.at("created").get<std::string>())) << j.at("created");
  EXPECT_EQ(j.at("started"), "");
  EXPECT_EQ(j.at("ended"), "");
  EXPECT_EQ(j.at("waiting_for"), json({"a1", "a3", "a4"}));
  const json& agents = j.at("agents");
  ASSERT_EQ(agents.size(), 4u);
  EXPECT_EQ(agents[0].at("id"), "a1");
  EXPECT_EQ(agents[0].at("leader"), "reference");
  EXPECT_EQ(agents[0].at("robot"), "agent1");
  EXPECT_EQ(agents[0].at("offset"), json({0.5, 0.8}));
  EXPECT_EQ(agents[0].at("robot_id"), 0);
  EXPECT_EQ(agents[0].at("assigned"), false);
  EXPECT_EQ(agents[1].at("robot_id"), 5);
  EXPECT_EQ(agents[1].at("assigned"), true);
  EXPECT_EQ(agents[1].at("offset"), json({0.5, -0.8}));
  EXPECT_EQ(agents[2].at("leader"), "a1");
  EXPECT_EQ(agents[2].at("refused"), true);
  EXPECT_EQ(agents[2].at("refusal"), "refused: bad gains");
  EXPECT_FALSE(agents[1].contains("refusal"));
  EXPECT_EQ(agents[3].at("leader"), "a2");
  EXPECT_EQ(agents[3].at("robot"), "agent2");
}

TEST(Experiment, ToJsonRunningAndEnded) {
  Experiment e = make(1.0);
  e.mark_started(100 * kS);
  json j = e.to_json(100 * kS + 2'500'000'000);
  EXPECT_EQ(j.at("status"), "running");
  EXPECT_DOUBLE_EQ(j.at("t").get<double>(), 2.5);
  EXPECT_TRUE(iso_shaped(j.at("started").get<std::string>())) << j.at("started");
  EXPECT_EQ(j.at("ended"), "");
  e.mark_ended(ExperimentStatus::kStopped, "user", 100 * kS + 4 * kS);
  j = e.to_json(200 * kS);
  EXPECT_EQ(j.at("status"), "stopped");
  EXPECT_EQ(j.at("stop_reason"), "user");
  EXPECT_DOUBLE_EQ(j.at("t").get<double>(), 4.0);
  EXPECT_TRUE(iso_shaped(j.at("ended").get<std::string>())) << j.at("ended");
  EXPECT_LE(j.at("started").get<std::string>(), j.at("ended").get<std::string>());
}

TEST(Iso8601, FormatsKnownTimesInUtc) {
  EXPECT_EQ(iso8601(1'700'000'000.0), "2023-11-14T22:13:20.000Z");
  EXPECT_EQ(iso8601(1'700'000'000.5), "2023-11-14T22:13:20.500Z");
  EXPECT_EQ(iso8601(951'782'400.25), "2000-02-29T00:00:00.250Z");  // a leap day
  EXPECT_EQ(iso8601(1.125), "1970-01-01T00:00:01.125Z");
  EXPECT_EQ(iso8601(4'102'444'799.0), "2099-12-31T23:59:59.000Z");
}

TEST(Iso8601, NoTimeIsAnEmptyString) {
  EXPECT_EQ(iso8601(0), "");
  EXPECT_EQ(iso8601(-5), "");
}

TEST(Iso8601, UnixNowIsARecentTime) {
  const double now = unix_now();
  EXPECT_GT(now, 1'600'000'000.0);  // after 2020
  EXPECT_TRUE(iso_shaped(iso8601(now)));
}

}  // namespace
}  // namespace testbed::server
