// Wheel odometry and its error analysis (spec section 6, paper eq. 21–22, Theorem 2).
#pragma once

#include <cstdint>
#include <random>

#include "control/plant.h"

namespace testbed::control {

struct Pose2 {
  double x = 0;      // [m], {U}
  double y = 0;      // [m], {U}
  double theta = 0;  // [rad]
};

// Dead-reckoning update from the wheel displacements Δr, Δl [m] of one period;
// l is half the wheel separation [m]. Exact for motion at constant v and ω.
Pose2 odometry_update(const Pose2& pose, double delta_right, double delta_left, double l);

struct EncoderConfig {
  int ticks_per_rev = 0;   // encoder resolution [ticks/rev]; 0 = ideal (no quantisation)
  double zeta = 0;         // additive error ζ on each wheel's displacement per period [m]
  double noise = 0;        // std of extra Gaussian noise per wheel per period [m], >= 0
  std::uint64_t seed = 1;  // seed of the noise generator

  // Throws std::invalid_argument naming the field.
  void validate() const;
};

struct WheelDisplacements {
  double right = 0;  // Δ̂r [m]
  double left = 0;   // Δ̂l [m]
};

// Encoders on both wheels: quantised counts of the true wheel angles, plus ζ and
// seeded noise on the displacement of each period. Deterministic for a given seed.
class EncoderModel {
 public:
  EncoderModel(const EncoderConfig& config, double wheel_radius);
  // True displacements of the period in, measured displacements out.
  WheelDisplacements read(double true_right, double true_left);
  // Accumulated tick counts (for a hardware-like interface).
  std::int64_t ticks_right() const { return ticks_r_; }
  std::int64_t ticks_left() const { return ticks_l_; }

 private:
  double quantise(double true_total, std::int64_t& ticks);
  EncoderConfig cfg_;
  double r_;
  double metres_per_tick_ = 0;
  double total_r_ = 0, total_l_ = 0;  // true cumulative displacement [m]
  std::int64_t ticks_r_ = 0, ticks_l_ = 0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

// Wheel displacements of one period from the body motion: Δr = Δs + l Δθ, Δl = Δs − l Δθ.
WheelDisplacements wheel_displacements(double distance, double delta_theta, double l);

// The dead-reckoning estimate of one robot, corrected by an absolute fix when one comes.
class OdometryEstimator {
 public:
  OdometryEstimator(const Pose2& start, double half_wheel_distance)
      : pose_(start), l_(half_wheel_distance) {}
  void update(const WheelDisplacements& w) { pose_ = odometry_update(pose_, w.right, w.left, l_); }
  void fix(const Pose2& absolute) { pose_ = absolute; }
  const Pose2& pose() const { return pose_; }

 private:
  Pose2 pose_;
  double l_;
};

// Theorem 2: ultimate bound on |z| with an absolute fix every N periods,
//   |z| ≤ (√2 Ke N ζ / (Kz γ′)) (Kz² + ωM²)^½,   γ′ ∈ (0, 1).
double theorem2_bound(double Ke, double Kz, int N, double zeta, double omega_max,
                      double gamma_prime);

}  // namespace testbed::control
