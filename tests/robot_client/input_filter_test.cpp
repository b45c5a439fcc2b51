// Tests robot_client/input_filter.*: the daemon never takes a REFERENCE, LEADER_STATE or
// command older than one it has taken, whether the network duplicated, reordered or
// delayed it, and tells duplicates from stale datagrams.
#include "robot_client/input_filter.h"

#include <gtest/gtest.h>

namespace testbed::robot {
namespace {

InputSample reference(std::uint32_t seq, double t, std::uint32_t experiment = 1) {
  InputSample in;
  in.kind = InputKind::kReference;
  in.experiment = experiment;
  in.seq = seq;
  in.reference.experiment = experiment;
  in.reference.t = t;
  return in;
}

InputSample leader(std::uint32_t seq, double t, std::uint32_t leader_id = 3,
                   std::uint32_t experiment = 1) {
  InputSample in;
  in.kind = InputKind::kLeader;
  in.experiment = experiment;
  in.seq = seq;
  in.leader.experiment = experiment;
  in.leader.leader_id = leader_id;
  in.leader.t = t;
  return in;
}

TEST(InputFilter, TakesNewerDatagramsAndDropsDuplicatesAndStaleOnes) {
  InputFilter f;
  EXPECT_EQ(f.take(reference(10, 1.00)), Freshness::kFresh);
  EXPECT_EQ(f.take(reference(10, 1.00)), Freshness::kDuplicate);  // the same datagram twice
  EXPECT_EQ(f.take(reference(12, 1.04)), Freshness::kFresh);
  EXPECT_EQ(f.take(reference(11, 1.02)), Freshness::kStale);  // overtaken by 12
  EXPECT_EQ(f.take(reference(12, 1.04)), Freshness::kDuplicate);
  EXPECT_EQ(f.take(reference(13, 1.06)), Freshness::kFresh);
}

TEST(InputFilter, AnOlderSampleInANewerDatagramIsStale) {
  // A leader's STATE relayed late is a new datagram of the server, with a new seq, but
  // its time says it is older than the one the follower has.
  InputFilter f;
  EXPECT_EQ(f.take(leader(20, 5.00)), Freshness::kFresh);
  EXPECT_EQ(f.take(leader(21, 4.98)), Freshness::kStale);
  EXPECT_EQ(f.take(leader(22, 5.00)), Freshness::kDuplicate);  // the same sample again
  EXPECT_EQ(f.take(leader(23, 5.02)), Freshness::kFresh);
}

TEST(InputFilter, StreamsAreApart) {
  // A follower switching between its leader and the reference gets both for a moment:
  // a newer REFERENCE does not make the LEADER_STATEs stale, nor the other way round.
  InputFilter f;
  EXPECT_EQ(f.take(leader(30, 2.0)), Freshness::kFresh);
  EXPECT_EQ(f.take(reference(31, 2.3)), Freshness::kFresh);
  EXPECT_EQ(f.take(leader(29, 1.98)), Freshness::kStale);
  EXPECT_EQ(f.take(leader(32, 2.02)), Freshness::kFresh);
  EXPECT_EQ(f.take(reference(33, 2.32)), Freshness::kFresh);
}

TEST(InputFilter, AnotherLeaderOrExperimentStartsTheTimeCheckAgain) {
  InputFilter f;
  EXPECT_EQ(f.take(leader(10, 50.0, 3)), Freshness::kFresh);
  EXPECT_EQ(f.take(leader(11, 0.5, 4)), Freshness::kFresh);  // a new leader robot
  EXPECT_EQ(f.take(reference(12, 30.0, 1)), Freshness::kFresh);
  EXPECT_EQ(f.take(reference(13, 0.02, 2)), Freshness::kFresh);  // a new experiment
}

TEST(InputFilter, AfterAWelcomeTheSequenceStartsAgainButTheTimeCheckStays) {
  InputFilter f;
  EXPECT_EQ(f.take(reference(5000, 12.0)), Freshness::kFresh);
  f.forget_sequence();  // a restarted server numbers from 1 again
  EXPECT_EQ(f.take(reference(3, 0.5, 2)), Freshness::kFresh);  // its new experiment
  EXPECT_EQ(f.take(reference(4, 0.52, 2)), Freshness::kFresh);
  // A WELCOME that only answered a repeated HELLO: an old datagram still in flight is
  // caught by its time.
  f.forget_sequence();
  EXPECT_EQ(f.take(reference(2, 0.48, 2)), Freshness::kStale);
  EXPECT_EQ(f.take(reference(9, 0.6, 2)), Freshness::kFresh);
}

TEST(InputFilter, ALeaderDaemonRestartedBeforeItsStartIsStale) {
  // A leader daemon that restarts reports its time since the new ASSIGN (near 0) until the
  // server starts it again at the experiment's time: its follower keeps what it has.
  InputFilter f;
  EXPECT_EQ(f.take(leader(100, 31.2)), Freshness::kFresh);
  EXPECT_EQ(f.take(leader(140, 0.1)), Freshness::kStale);
  EXPECT_EQ(f.take(leader(150, 33.9)), Freshness::kFresh);
}

TEST(CommandFilter, AStartDeliveredAfterTheStopIsStale) {
  CommandFilter f;
  EXPECT_EQ(f.take(7), Freshness::kFresh);      // ASSIGN
  EXPECT_EQ(f.take(9), Freshness::kFresh);      // START
  EXPECT_EQ(f.take(9), Freshness::kDuplicate);  // the network's copy
  EXPECT_EQ(f.take(12), Freshness::kFresh);     // a resent START copy: a new seq
  EXPECT_EQ(f.take(40), Freshness::kFresh);     // STOP
  EXPECT_EQ(f.take(11), Freshness::kStale);     // a START copy overtaken by the STOP
  f.forget_sequence();
  EXPECT_EQ(f.take(1), Freshness::kFresh);
}

}  // namespace
}  // namespace testbed::robot
