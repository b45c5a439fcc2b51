// Tests robot_client/input.*: extrapolate() of a REFERENCE (Taylor expansion) and of a
// LEADER_STATE (the unicycle integrated at its reported rates) to the loop's time.
#include "robot_client/input.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "control/trajectory.h"

namespace testbed::robot {
namespace {

protocol::Reference to_reference(const control::ReferenceSample& s) {
  const control::LeaderInfo li = control::leader_from_reference(s);
  protocol::Reference r;
  r.experiment = 1;
  r.t = s.t;
  r.p = {s.p.x(), s.p.y()};
  r.dp = {s.dp.x(), s.dp.y()};
  r.ddp = {s.ddp.x(), s.ddp.y()};
  r.d3p = {s.d3p.x(), s.d3p.y()};
  r.vd = li.vd, r.omegad = li.omegad;
  r.vd_dot = li.vd_dot, r.omegad_dot = li.omegad_dot;
  r.vd_ddot = li.vd_ddot, r.omegad_ddot = li.omegad_ddot;
  return r;
}

InputSample reference_input(const protocol::Reference& r) {
  InputSample in;
  in.kind = InputKind::kReference;
  in.experiment = r.experiment;
  in.seq = 1;
  in.reference = r;
  return in;
}

InputSample leader_input(const protocol::LeaderState& l) {
  InputSample in;
  in.kind = InputKind::kLeader;
  in.experiment = l.experiment;
  in.seq = 1;
  in.leader = l;
  return in;
}

TEST(InputSample, TimeIsTheMessagesOwn) {
  protocol::Reference r;
  r.t = 2.5;
  EXPECT_EQ(reference_input(r).t(), 2.5);
  protocol::LeaderState l;
  l.t = 4.25;
  EXPECT_EQ(leader_input(l).t(), 4.25);
}

TEST(Extrapolate, CircleReferenceTwentyMillisecondsAheadMatchesTheCircle) {
  // A tight circle (R = 0.5 m, ω = 1 rad/s) so that the higher-order terms matter.
  const control::CircleTrajectory circle(0.5, 1.0, 0.2, -0.3, 0.7);
  for (const double t0 : {0.0, 1.3, 17.9}) {
    const InputSample in = reference_input(to_reference(circle.sample(t0)));
    const double t = t0 + 0.02;
    const control::LeaderInfo got = extrapolate(in, t);
    const control::LeaderInfo want = control::leader_from_reference(circle.sample(t));
    // The sample carries derivatives up to the third: the expansion is third order in p,
    // second in ṗ, first in p̈, so the first terms left out are d⁴p Δ⁴/24, Δ³/6, Δ²/2
    // with |d⁴p| = V ω³ = 0.5 m/s⁴ (3e-9 m, 7e-7 m/s, 1e-4 m/s²).
    EXPECT_LT((got.p - want.p).norm(), 1e-8) << t0;
    EXPECT_LT((got.dp - want.dp).norm(), 1e-6) << t0;
    EXPECT_LT((got.ddp - want.ddp).norm(), 1.1e-4) << t0;
    EXPECT_NEAR(got.vd, 0.5, 1e-6) << t0;
    EXPECT_NEAR(got.omegad, 1.0, 2.5e-4) << t0;  // from ṗ and p̈: the p̈ error over V
    // It really moved: 1 cm along the circle.
    const Eigen::Vector2d from(in.reference.p[0], in.reference.p[1]);
    EXPECT_NEAR((got.p - from).norm(), 0.01, 1e-5);
  }
}

TEST(Extrapolate, PaperCircleReferenceIsExactToRoundOff) {
  const control::CircleTrajectory circle(0.5, 0.1, 0, 0, 0);
  const InputSample in = reference_input(to_reference(circle.sample(10.0)));
  const control::LeaderInfo got = extrapolate(in, 10.02);
  const control::ReferenceSample want = circle.sample(10.02);
  EXPECT_LT((got.p - want.p).norm(), 1e-9);
  EXPECT_LT((got.dp - want.dp).norm(), 1e-9);
}

TEST(Extrapolate, PaperCircleHalfASecondAheadOrBehindStaysOnTheCircle) {
  // The horizon of a 50 ms link at time scale 10: along the path, the circle is exact.
  const control::CircleTrajectory circle(0.5, 0.1, 0, 0, 0);
  const InputSample in = reference_input(to_reference(circle.sample(10.0)));
  for (const double d : {0.6, 0.3, -0.2}) {
    const control::LeaderInfo got = extrapolate(in, 10.0 + d);
    const control::LeaderInfo want = control::leader_from_reference(circle.sample(10.0 + d));
    EXPECT_LT((got.p - want.p).norm(), 1e-10) << d;
    EXPECT_LT((got.dp - want.dp).norm(), 1e-12) << d;
    EXPECT_LT((got.ddp - want.ddp).norm(), 1e-12) << d;
    EXPECT_NEAR(got.vd, 0.5, 1e-12) << d;
    EXPECT_NEAR(got.omegad, 0.1, 1e-12) << d;
  }
}

TEST(Extrapolate, LemniscateHalfASecondAheadIsBetterThanTheCartesianExpansion) {
  // The paper's simulated lemniscate (a = 10 m, c = 0.1 rad/s), along its whole loop.
  const control::LemniscateTrajectory lem(10, 0.1);
  for (const double t0 : {0.0, 5.0, 15.7, 24.0, 40.0}) {
    const control::ReferenceSample s = lem.sample(t0);
    const InputSample in = reference_input(to_reference(s));
    const double d = 0.5;
    const control::LeaderInfo got = extrapolate(in, t0 + d);
    const control::LeaderInfo want = control::leader_from_reference(lem.sample(t0 + d));
    const Eigen::Vector2d taylor_p = s.p + d * s.dp + d * d / 2 * s.ddp + d * d * d / 6 * s.d3p;
    const Eigen::Vector2d taylor_dp = s.dp + d * s.ddp + d * d / 2 * s.d3p;
    std::printf("t0 %4.1f: |p| error %.2e m (Taylor %.2e), |dp| error %.2e m/s (Taylor %.2e)\n", t0,
                (got.p - want.p).norm(), (taylor_p - want.p).norm(), (got.dp - want.dp).norm(),
                (taylor_dp - want.dp).norm());
    EXPECT_LT((got.p - want.p).norm(), 1e-5) << t0;
    EXPECT_LT((got.dp - want.dp).norm(), 1e-4) << t0;
    EXPECT_LT((got.p - want.p).norm(), (taylor_p - want.p).norm()) << t0;
    EXPECT_LT((got.dp - want.dp).norm(), (taylor_dp - want.dp).norm()) << t0;
    EXPECT_NEAR(got.omegad, want.omegad, 1e-4) << t0;
  }
}

TEST(Extrapolate, AReferenceAtRestUsesTheTaylorExpansion) {
  // A corner reference stops at its corner (no heading there): no NaN, and the expansion.
  protocol::Reference r;
  r.t = 1.0;
  r.p = {0.5, 0.5};
  r.ddp = {0.2, 0};
  const control::LeaderInfo li = extrapolate(reference_input(r), 1.1);
  EXPECT_NEAR(li.p.x(), 0.5 + 0.5 * 0.2 * 0.01, 1e-15);
  EXPECT_EQ(li.p.y(), 0.5);
  EXPECT_TRUE(std::isfinite(li.omegad));
}

TEST(Extrapolate, LeaderTurningAtConstantSpeedFollowsItsArc) {
  protocol::LeaderState l;
  l.experiment = 3, l.leader_id = 2, l.t = 8.0;
  l.x = 1.5, l.y = -0.4, l.theta = 2.0;
  l.v = 0.5, l.omega = 0.8, l.v_dot = 0, l.omega_dot = 0;
  const InputSample in = leader_input(l);
  for (const double d : {0.001, 0.02, 0.1, 0.25}) {
    const control::LeaderInfo got = extrapolate(in, l.t + d);
    const double th = l.theta + l.omega * d, rad = l.v / l.omega;
    const double x = l.x + rad * (std::sin(th) - std::sin(l.theta));
    const double y = l.y - rad * (std::cos(th) - std::cos(l.theta));
    EXPECT_NEAR(got.p.x(), x, 1e-9) << d;
    EXPECT_NEAR(got.p.y(), y, 1e-9) << d;
    EXPECT_NEAR(got.dp.x(), l.v * std::cos(th), 1e-12) << d;
    EXPECT_NEAR(got.dp.y(), l.v * std::sin(th), 1e-12) << d;
    // p̈ = v ω (−sin θ, cos θ) at constant speed.
    EXPECT_NEAR(got.ddp.x(), -l.v * l.omega * std::sin(th), 1e-12) << d;
    EXPECT_NEAR(got.ddp.y(), l.v * l.omega * std::cos(th), 1e-12) << d;
    EXPECT_DOUBLE_EQ(got.vd, l.v);
    EXPECT_DOUBLE_EQ(got.omegad, l.omega);
  }
}

TEST(Extrapolate, StraightLeaderAcceleratingCoversTheKinematicDistance) {
  protocol::LeaderState l;
  l.t = 1.0, l.x = 0, l.y = 0, l.theta = 0.5, l.v = 0.2, l.omega = 0, l.v_dot = 0.4;
  const double d = 0.05;
  const control::LeaderInfo got = extrapolate(leader_input(l), l.t + d);
  const double s = l.v * d + 0.5 * l.v_dot * d * d;
  EXPECT_NEAR(got.p.x(), s * std::cos(0.5), 1e-12);
  EXPECT_NEAR(got.p.y(), s * std::sin(0.5), 1e-12);
  EXPECT_NEAR(got.vd, l.v + l.v_dot * d, 1e-12);
}

TEST(Extrapolate, ALeadersAccelerationsAreHeldForTheRateHorizonOnly) {
  // A leader braking hard (1 m/s, −5 m/s²), predicted 0.74 s ahead (its state two slow
  // hops away): held for ever, the braking would carry it 0.63 m backwards.
  protocol::LeaderState l;
  l.t = 2.0, l.x = 0, l.y = 0, l.theta = 0;
  l.v = 1.0, l.v_dot = -5.0, l.omega = 0.1, l.omega_dot = 0.4;
  const control::LeaderInfo far = extrapolate(leader_input(l), l.t + 0.74, 0.25);
  EXPECT_NEAR(far.vd, 1.0 - 5.0 * 0.25, 1e-12);
  EXPECT_NEAR(far.omegad, 0.1 + 0.4 * 0.25, 1e-12);
  EXPECT_EQ(far.vd_dot, 0.0);  // the acceleration is over
  EXPECT_EQ(far.omegad_dot, 0.0);
  EXPECT_GT(far.p.x(), -0.1);
  EXPECT_LT(far.p.x(), 0.2);
  // Within the horizon, the unicycle at its accelerations, as without one.
  const control::LeaderInfo near = extrapolate(leader_input(l), l.t + 0.2, 0.25);
  const control::LeaderInfo open = extrapolate(leader_input(l), l.t + 0.2, 1e9);
  EXPECT_NEAR(near.p.x(), open.p.x(), 1e-12);
  EXPECT_NEAR(near.p.y(), open.p.y(), 1e-12);
  EXPECT_NEAR(near.vd, 1.0 - 5.0 * 0.2, 1e-12);
  EXPECT_EQ(near.vd_dot, -5.0);
}

TEST(Extrapolate, ZeroDeltaReturnsTheReferenceMessageValues) {
  // Deliberately inconsistent values: they must come through untouched, not recomputed.
  protocol::Reference r;
  r.t = 3.0;
  r.p = {1.25, -2.5};
  r.dp = {0.3, 0.4};
  r.ddp = {-0.05, 0.07};
  r.d3p = {9, 9};
  r.vd = 0.77, r.omegad = -0.33;
  r.vd_dot = 0.11, r.omegad_dot = 0.22, r.vd_ddot = 0.44, r.omegad_ddot = 0.88;
  const control::LeaderInfo li = extrapolate(reference_input(r), 3.0);
  EXPECT_EQ(li.p.x(), 1.25);
  EXPECT_EQ(li.p.y(), -2.5);
  EXPECT_EQ(li.dp.x(), 0.3);
  EXPECT_EQ(li.dp.y(), 0.4);
  EXPECT_EQ(li.ddp.x(), -0.05);
  EXPECT_EQ(li.ddp.y(), 0.07);
  EXPECT_EQ(li.vd, 0.77);
  EXPECT_EQ(li.omegad, -0.33);
  EXPECT_EQ(li.vd_dot, 0.11);
  EXPECT_EQ(li.omegad_dot, 0.22);
  EXPECT_EQ(li.vd_ddot, 0.44);
  EXPECT_EQ(li.omegad_ddot, 0.88);
}

TEST(Extrapolate, ZeroDeltaReturnsTheLeaderStateValues) {
  protocol::LeaderState l;
  l.t = 6.5, l.x = -1.0, l.y = 2.0, l.theta = -0.6, l.v = 0.35, l.omega = 0.2;
  l.v_dot = 0.1, l.omega_dot = -0.05;
  const control::LeaderInfo li = extrapolate(leader_input(l), 6.5);
  EXPECT_EQ(li.p.x(), -1.0);
  EXPECT_EQ(li.p.y(), 2.0);
  EXPECT_EQ(li.vd, 0.35);
  EXPECT_EQ(li.omegad, 0.2);
  EXPECT_DOUBLE_EQ(li.dp.x(), 0.35 * std::cos(-0.6));
  EXPECT_DOUBLE_EQ(li.dp.y(), 0.35 * std::sin(-0.6));
  EXPECT_EQ(li.vd_dot, 0.1);
  EXPECT_EQ(li.omegad_dot, -0.05);
}

// ---- awaits_leader_tick: a follower of a robot waits for its leader's state of its tick ----

InputSample leader_at(double t, std::uint32_t experiment = 1) {
  InputSample in;
  in.kind = InputKind::kLeader;
  in.experiment = experiment;
  in.seq = 1;
  in.leader.experiment = experiment;
  in.leader.t = t;
  return in;
}

TEST(AwaitsLeaderTick, AnOlderStateOfItsExperimentIsWaitedPast) {
  EXPECT_TRUE(awaits_leader_tick(leader_at(0.95), 1, 1.0, 20));   // the tick before
  EXPECT_TRUE(awaits_leader_tick(leader_at(0.90), 1, 1.0, 20));   // two before
  EXPECT_TRUE(awaits_leader_tick(leader_at(0.99), 1, 1.0, 100));  // the tick before at 100 Hz
}

TEST(AwaitsLeaderTick, ALeaderThatDoesNotKeepUpIsNotWaitedFor) {
  // Older than kLeaderWait (4) periods: lost, or a link slower than the wait (40 ms at time
  // scale 10 is 40 ticks at 100 Hz); its data is extrapolated at once, as before.
  EXPECT_TRUE(awaits_leader_tick(leader_at(0.80), 1, 1.0, 20));   // 4 periods old
  EXPECT_FALSE(awaits_leader_tick(leader_at(0.75), 1, 1.0, 20));  // 5
  EXPECT_FALSE(awaits_leader_tick(leader_at(0.60), 1, 1.0, 100));
}

TEST(AwaitsLeaderTick, TheStateOfItsTickOrANewerOneIsNot) {
  EXPECT_FALSE(awaits_leader_tick(leader_at(1.0), 1, 1.0, 20));
  // Time stamps of the same tick computed on another daemon: within half a period.
  EXPECT_FALSE(awaits_leader_tick(leader_at(1.0 - 1e-9), 1, 1.0, 20));
  EXPECT_FALSE(awaits_leader_tick(leader_at(1.05), 1, 1.0, 20));  // a leader a tick ahead
}

TEST(AwaitsLeaderTick, NothingOfItsExperimentOrAReferenceIsNotWaitedFor) {
  EXPECT_FALSE(awaits_leader_tick(leader_at(0.95, 2), 1, 1.0, 20));  // another experiment's
  EXPECT_FALSE(awaits_leader_tick(leader_at(0.95), 0, 1.0, 20));     // no experiment
  EXPECT_FALSE(awaits_leader_tick(InputSample{}, 1, 1.0, 20));      // nothing yet
  InputSample ref = leader_at(0.95);
  ref.kind = InputKind::kReference;
  ref.reference.experiment = 1;
  ref.reference.t = 0.95;
  EXPECT_FALSE(awaits_leader_tick(ref, 1, 1.0, 20));
}

}  // namespace
}  // namespace testbed::robot
