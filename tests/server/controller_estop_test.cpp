// Tests E-STOP in server/experiment_controller.* (controller_estop.cpp) on a fake clock:
// a round sent to every daemon, the run it stops without a STOP, the operator's UDP
// request and its reports, a daemon that never ACKs.
#include <gtest/gtest.h>

#include "tests/server/controller_fixture.h"

namespace testbed::server::test {
namespace {

TEST_F(Core, EstopStopsTheRunAndEstopsEveryDaemon) {
  const int id = running();
  join("x9");  // in no experiment: E-STOPped too
  run_for(kStartLeadNs + 200 * kMs);
  const CommandResult r = estop("http");
  ASSERT_EQ(r.status, CommandStatus::kOk);
  EXPECT_EQ(r.body, json({{"estop", true}, {"robots", 3}}));
  for (const char* name : {"a1", "a2", "x9"})
    EXPECT_EQ(count<protocol::Estop>(daemons_[name]), 1u) << name;
  EXPECT_EQ(count<protocol::Stop>(daemons_["a1"]), 0u);  // the ESTOP is the stop
  EXPECT_EQ(core_.experiment(now_, id).body["status"], "stopped");
  EXPECT_EQ(core_.experiment(now_, id).body["stop_reason"], "estop");
  EXPECT_EQ(core_.next_stream_ns(), 0);
  ASSERT_EQ(events("estop").size(), 2u);  // the experiment's, and the server's
  EXPECT_EQ(events("estop")[1]["detail"]["source"], "http");
  for (const char* name : {"a1", "a2", "x9"}) ack<protocol::Estop>(daemons_[name]);
  EXPECT_TRUE(core_.idle());
  run_for(4 * kS);
  EXPECT_TRUE(events("estop_unacknowledged").empty());
}

TEST_F(Core, AnOperatorsUdpEstopIsReportedAtOnceAndWhenEveryDaemonAcked) {
  Daemon& a1 = join("a1");
  Daemon& a2 = join("a2");
  Daemon op = daemon("operator");
  feed(op, protocol::Estop{}, protocol::kOperatorId);
  auto reports = sent_.to<protocol::EstopReport>(op.endpoint);
  ASSERT_EQ(reports.size(), 1u);
  EXPECT_EQ(reports[0].second.done, 0);
  EXPECT_EQ(reports[0].second.robots, 2u);
  EXPECT_EQ(reports[0].second.acked_seq, op.seq);
  ack<protocol::Estop>(a1);
  EXPECT_EQ(sent_.to<protocol::EstopReport>(op.endpoint).size(), 1u);
  ack<protocol::Estop>(a2);
  reports = sent_.to<protocol::EstopReport>(op.endpoint);
  ASSERT_EQ(reports.size(), 2u);
  EXPECT_EQ(reports[1].second.done, 1);
  EXPECT_EQ(reports[1].second.acked, 2u);
  // The request again (its report lost): answered again, no new round.
  feed(op, protocol::Estop{}, protocol::kOperatorId);
  reports = sent_.to<protocol::EstopReport>(op.endpoint);
  ASSERT_EQ(reports.size(), 3u);
  EXPECT_EQ(reports[2].second.done, 1);
  EXPECT_EQ(count<protocol::Estop>(a1), 1u);
  // Forgotten 5 s after: a new request is a new round.
  now_ += 6 * kS;
  feed(op, protocol::Estop{}, protocol::kOperatorId);
  EXPECT_EQ(count<protocol::Estop>(a1), 2u);
}

TEST_F(Core, ADaemonThatNeverAcksEndsTheRoundUnacknowledged) {
  Daemon& a1 = join("a1");
  Daemon& a2 = join("a2");
  Daemon op = daemon("operator");
  silent_.insert("a2");
  silent_.insert("operator");
  feed(op, protocol::Estop{}, protocol::kOperatorId);
  ack<protocol::Estop>(a1);
  run_for(2 * kS);
  EXPECT_TRUE(events("estop_unacknowledged").empty());
  EXPECT_GT(count<protocol::Estop>(a2), 10u);  // resent all along
  run_for(2 * kS);
  ASSERT_EQ(events("estop_unacknowledged").size(), 1u);
  EXPECT_EQ(events("estop_unacknowledged")[0]["detail"], json({{"robots", 2}, {"acked", 1}}));
  const auto reports = sent_.to<protocol::EstopReport>(op.endpoint);
  ASSERT_EQ(reports.size(), 2u);
  EXPECT_EQ(reports[1].second.done, 1);
  EXPECT_EQ(reports[1].second.robots, 2u);
  EXPECT_EQ(reports[1].second.acked, 1u);
}

TEST_F(Core, AnEstopWithNoDaemonsIsDoneAtOnce) {
  Daemon op = daemon("operator");
  feed(op, protocol::Estop{}, protocol::kOperatorId);
  const auto reports = sent_.to<protocol::EstopReport>(op.endpoint);
  ASSERT_EQ(reports.size(), 1u);
  EXPECT_EQ(reports[0].second.done, 1);
  EXPECT_EQ(reports[0].second.robots, 0u);
}

}  // namespace
}  // namespace testbed::server::test
