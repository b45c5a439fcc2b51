// The control step does no heap allocation: proved with a counting operator new.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "control/controller.h"
#include "control/odometry.h"
#include "control/plant.h"

// The replacement operators below pair malloc/free on purpose.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t n) {
  if (g_counting) ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace testbed::control {
namespace {

TEST(Allocation, CounterSeesAllocations) {
  g_allocations = 0;
  g_counting = true;
  auto* p = new int(3);
  g_counting = false;
  delete p;
  EXPECT_EQ(g_allocations, 1);
}

TEST(Allocation, ControlStepDoesNotAllocate) {
  RobotParams p = agent1_params();
  p.max_torque = 2.0;
  FollowerConfig c;
  c.lx_off = 0.5;
  c.ly_off = 0.8;
  c.ly_comp = LyCompMode::kSmooth;
  c.ly_derivatives = true;
  const LemniscateTrajectory lem(10, 0.1);
  EncoderModel enc({.ticks_per_rev = 2048, .zeta = 1e-4, .noise = 1e-5, .seed = 3}, p.r);
  RobotState s{10.9, -1, 1.57, 0, 0};
  Pose2 est{s.x, s.y, s.theta};
  g_allocations = 0;
  g_counting = true;
  for (int k = 0; k < 1000; ++k) {
    const double t = k * 1e-3;
    const LeaderInfo li = leader_from_reference(lem.sample(t));
    const ControlOutput o = compute_control(p, c, s, li);
    const LeaderInfo as_leader = leader_from_robot(p, s, o.u);
    const ControlOutput o2 = compute_control(p, c, s, as_leader);
    double ds = 0;
    const double th = s.theta;
    s = rk4_step(p, s, o.u, 1e-3, &ds);
    const auto w = enc.read(ds + p.l * (s.theta - th), ds - p.l * (s.theta - th));
    est = odometry_update(est, w.right, w.left, p.l);
    (void)o2;
  }
  g_counting = false;
  EXPECT_EQ(g_allocations, 0);
}

}  // namespace
}  // namespace testbed::control
