// The leader–follower backstepping law (spec section 2, paper eq. 4–13) and its
// pure-tracking special case (section 3: zero offsets, no compensation).
//
// Frames: positions and velocities of the leader in the world frame {U}; the error e
// and the backstepping variable z in the follower's body frame {B} (x forward, y left).
// The law drives the leader's point pd to the point (LX, LY) of the follower's frame.
#pragma once

#include <Eigen/Core>

#include "control/ly_comp.h"
#include "control/plant.h"
#include "control/robot_params.h"
#include "control/trajectory.h"

namespace testbed::control {

struct Gains {
  double Ke = 1.5;  // error gain [1/s], > 0
  double Kz = 10;   // backstepping gain [1/s], > 0
  double L = 0.05;  // safety length [m], > 0 (keeps A invertible)

  // Throws std::invalid_argument naming the field.
  void validate() const;
};

struct FollowerConfig {
  double lx_off = 0;                       // Lxoff, along-track separation [m], >= 0
  double ly_off = 0;                       // Lyoff, lateral separation [m] (+ = leader to the left)
  LyCompMode ly_comp = LyCompMode::kNone;  // curvature compensation of LY
  // Compute L̇Y, L̈Y from the leader's curvature rate instead of neglecting them
  // (the paper's Remark 3 neglects them). Needs ly_comp none or smooth.
  bool ly_derivatives = false;
  Gains gains;

  // Throws std::invalid_argument naming the field; "smooth" needs 0 < Lxoff < 0.9.
  void validate() const;
};

// The pure-tracking configuration (spec section 3): LX = L, LY = 0.
FollowerConfig pure_tracking(const Gains& gains);

// What a follower knows of its leader at the control instant.
struct LeaderInfo {
  Eigen::Vector2d p = Eigen::Vector2d::Zero();    // pd [m], {U}
  Eigen::Vector2d dp = Eigen::Vector2d::Zero();   // ṗd [m/s], {U}
  Eigen::Vector2d ddp = Eigen::Vector2d::Zero();  // p̈d [m/s²], {U}
  double vd = 0;                                  // leader speed Vd [m/s]
  double omegad = 0;                              // leader turn rate ωd [rad/s]
  // Rates of Vd and ωd, used only with FollowerConfig::ly_derivatives.
  double vd_dot = 0, omegad_dot = 0;    // [m/s²], [rad/s²]
  double vd_ddot = 0, omegad_ddot = 0;  // [m/s³], [rad/s³]
};

// Virtual leader from a reference sample: Vd = |ṗd|, ωd = (ẋÿ − ẏẍ)/Vd² (0 when
// Vd = 0), with their first two rates from the sample's higher derivatives.
LeaderInfo leader_from_reference(const ReferenceSample& r);

// Robot leader with state s and current input u (spec section 2): pd = (x, y),
// ṗd = v (cos θ, sin θ), p̈d = v̇ (cos θ, sin θ) + v ω (−sin θ, cos θ), with v̇, ω̇ from
// the plant. The second rates of v, ω need the rate of u and are taken as 0.
LeaderInfo leader_from_robot(const RobotParams& params, const RobotState& s, const BodyInputs& u);

// Same, from a leader's reported state and accelerations (v̇, ω̇) as sent on the wire.
LeaderInfo leader_from_motion(double x, double y, double theta, double v, double omega,
                              double v_dot, double omega_dot);

struct ControlOutput {
  Eigen::Vector2d e = Eigen::Vector2d::Zero();      // tracking error in {B} [m]
  Eigen::Vector2d e_dot = Eigen::Vector2d::Zero();  // ė [m/s]
  Eigen::Vector2d z = Eigen::Vector2d::Zero();      // backstepping variable [m/s]
  double lx = 0, ly = 0;                            // LX, LY [m]
  double ly_dot = 0, ly_ddot = 0;                   // L̇Y [m/s], L̈Y [m/s²] used
  BodyInputs u_cmd;                                 // (u1, u2) the law asks for
  BodyInputs u;                                     // (u1, u2) applied, after the torque limit
  WheelTorques tau;                                 // wheel torques applied [N m]
  bool saturated = false;                           // a wheel torque was clamped to ±max_torque
};

// One evaluation of the law. Preconditions: params and config validated.
// No allocation, no IO; a pure function of its arguments.
ControlOutput compute_control(const RobotParams& params, const FollowerConfig& config,
                              const RobotState& state, const LeaderInfo& leader) noexcept;

}  // namespace testbed::control
