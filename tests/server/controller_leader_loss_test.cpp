// Tests the leader-loss policy of server/experiment_controller.* (controller_leader_loss.cpp)
// on a fake clock: a robot leader lost and back under `leader_loss` "stop" and
// "reference", the re-ASSIGNs with composed offsets, both streams during a switch, and the
// switch back only once the leader has converged.
#include <gtest/gtest.h>

#include "server/leader_policy.h"
#include "tests/server/controller_fixture.h"

namespace testbed::server::test {
namespace {

using protocol::Mode;

class LeaderLoss : public Core {
 protected:
  // Runs with a1 silent until it is marked lost (kLostAfterNs and a tick).
  void lose_a1() {
    silent_.insert("a1");
    run_for(kLostAfterNs + 100 * kMs);
    ASSERT_EQ(events("lost").size(), 1u);
    EXPECT_EQ(events("lost")[0]["agent"], "a1");
  }
  Daemon& a1() { return daemons_["a1"]; }
  Daemon& a2() { return daemons_["a2"]; }
};

TEST_F(LeaderLoss, UnderStopTheFollowerIsToldNothingAndItsDaemonStopsByItself) {
  const int id = running("stop");
  run_for(kStartLeadNs + 500 * kMs);
  lose_a1();
  ASSERT_EQ(events("leader_lost").size(), 1u);
  EXPECT_EQ(events("leader_lost")[0]["agent"], "a2");
  EXPECT_EQ(events("leader_lost")[0]["detail"]["policy"], "stop");
  run_for(kS);
  EXPECT_EQ(count<protocol::Assign>(a2()), 1u);  // only its first
  EXPECT_EQ(count<protocol::Reference>(a2()), 0u);
  EXPECT_EQ(core_.experiment(now_, id).body["agents"][1]["follows"], "a1");
  // a1 is heard again: recovered, and its follower's leader is back.
  silent_.erase("a1");
  feed(a1(), state(id, Mode::kRunning, 2.0));
  EXPECT_EQ(events("recovered").size(), 1u);
  ASSERT_EQ(events("leader_back").size(), 1u);
  EXPECT_EQ(events("leader_back")[0]["agent"], "a2");
  EXPECT_EQ(count<protocol::LeaderState>(a2()), 1u);  // relayed again at once
  EXPECT_EQ(core_.experiment(now_, id).body["status"], "running");
}

TEST_F(LeaderLoss, UnderReferenceTheFollowerSwitchesToTheReferenceAndBackOnceItsLeaderConverged) {
  const int id = running("reference");
  run_for(kStartLeadNs + 500 * kMs);
  lose_a1();
  ASSERT_EQ(events("leader_lost").size(), 1u);
  EXPECT_EQ(events("leader_lost")[0]["detail"]["policy"], "reference");
  // Re-ASSIGNed to the reference with the chain's offsets composed.
  const auto assigns = sent_.to<protocol::Assign>(a2().endpoint);
  ASSERT_EQ(assigns.size(), 2u);
  const protocol::Assign& to_ref = assigns[1].second;
  EXPECT_EQ(to_ref.leader_is_robot, 0);
  EXPECT_EQ(to_ref.leader_name.str(), "reference");
  const control::FollowerConfig composed =
      composed_follower(scenario::parse_scenario_text(two_agents("reference", 20), "s"), 1);
  EXPECT_EQ(to_ref.lx_off, composed.lx_off);
  EXPECT_EQ(to_ref.ly_off, composed.ly_off);
  EXPECT_EQ(core_.experiment(now_, id).body["agents"][1]["follows"], "reference");

  // Until the ACK both streams reach it: the REFERENCE, and a1's states were it heard.
  const std::size_t refs_before = count<protocol::Reference>(a2());
  run_for(100 * kMs);
  EXPECT_GT(count<protocol::Reference>(a2()), refs_before);
  ack<protocol::Assign>(a2());  // of its resend: any of its seqs ACKs it
  const std::size_t sent_on_reference = count<protocol::Assign>(a2());
  ASSERT_EQ(events("rerouted").size(), 1u);
  EXPECT_EQ(events("rerouted")[0]["detail"]["follows"], "reference");

  // a1 back but not converged (|e| = 0.05 m): a2 stays on the reference.
  silent_.erase("a1");
  feed(a1(), state(id, Mode::kRunning, 1.5, 0.05));
  EXPECT_EQ(events("leader_back").size(), 1u);
  EXPECT_EQ(count<protocol::LeaderState>(a2()), 0u);  // not relayed to a follower on the reference
  run_for(200 * kMs);
  EXPECT_EQ(count<protocol::Assign>(a2()), sent_on_reference);
  // Converged (|e| < kLeaderBackError): back to following a1.
  feed(a1(), state(id, Mode::kRunning, 1.7, 0.01));
  run_for(50 * kMs);
  const auto back = sent_.to<protocol::Assign>(a2().endpoint);
  ASSERT_EQ(back.size(), sent_on_reference + 1);
  EXPECT_EQ(back.back().second.leader_is_robot, 1);
  EXPECT_EQ(back.back().second.leader_id, a1().id);
  EXPECT_EQ(back.back().second.lx_off, 0.5);
  feed(a1(), state(id, Mode::kRunning, 1.8, 0.01));
  EXPECT_EQ(count<protocol::LeaderState>(a2()), 1u);  // switching: relayed already
  ack<protocol::Assign>(a2());
  ASSERT_EQ(events("rerouted").size(), 2u);
  EXPECT_EQ(events("rerouted")[1]["detail"]["follows"], "a1");
  const std::size_t refs_after = count<protocol::Reference>(a2());
  run_for(200 * kMs);
  EXPECT_EQ(count<protocol::Reference>(a2()), refs_after);  // the REFERENCE no longer
  EXPECT_EQ(core_.experiment(now_, id).body["agents"][1]["follows"], "a1");
}

TEST_F(LeaderLoss, AFollowerThatNeverAcksItsRerouteIsSaidSo) {
  running("reference");
  run_for(kStartLeadNs + 100 * kMs);
  silent_.insert("a1");
  silent_.insert("a2");  // both lost; a2's re-ASSIGN goes unanswered
  run_for(kLostAfterNs + 100 * kMs);
  EXPECT_EQ(count<protocol::Assign>(a2()), 2u);
  run_for(ReliableSender::kMaxTries * ReliableSender::kResendNs + 200 * kMs);
  ASSERT_EQ(events("reroute_failed").size(), 1u);
  EXPECT_EQ(events("reroute_failed")[0]["detail"]["outcome"], "no answer");
}

TEST_F(LeaderLoss, AFollowerRejoiningWhileItsLeaderIsLostIsAssignedToTheReference) {
  const int id = running("reference");
  run_for(kStartLeadNs + 100 * kMs);
  lose_a1();
  ack<protocol::Assign>(a2());  // on the reference
  // a2's daemon comes back from another endpoint (the same process, its socket re-opened):
  // assigned afresh as it stands, to the reference, and started at once.
  a2().endpoint.port(a2().endpoint.port() + 1000);
  a2().seq = 0;
  ASSERT_NE(hello(a2()), 0u);
  EXPECT_EQ(events("rejoined").size(), 1u);
  run_for(50 * kMs);
  const auto assigns = sent_.to<protocol::Assign>(a2().endpoint);
  ASSERT_EQ(assigns.size(), 1u);
  EXPECT_EQ(assigns[0].second.leader_name.str(), "reference");
  ack<protocol::Assign>(a2());
  EXPECT_EQ(count<protocol::Start>(a2()), 1u);
  EXPECT_EQ(core_.experiment(now_, id).body["agents"][1]["assigned"], true);
}

}  // namespace
}  // namespace testbed::server::test
