#include "control/odometry.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace testbed::control {

Pose2 odometry_update(const Pose2& p, double dr, double dl, double l) {
  const double delta = (dr + dl) / 2.0;
  const double big_theta = (dr - dl) / (2.0 * l);
  Pose2 n;
  n.theta = p.theta + big_theta;
  if (big_theta == 0.0) {
    n.x = p.x + delta * std::cos(p.theta);
    n.y = p.y + delta * std::sin(p.theta);
  } else {
    const double k = delta / big_theta;
    n.x = p.x + k * (std::sin(n.theta) - std::sin(p.theta));
    n.y = p.y - k * (std::cos(n.theta) - std::cos(p.theta));
  }
  return n;
}

void EncoderConfig::validate() const {
  if (ticks_per_rev < 0) throw std::invalid_argument("ticks_per_rev: must be >= 0 (0 = ideal)");
  if (!std::isfinite(zeta)) throw std::invalid_argument("zeta: must be finite");
  if (!(std::isfinite(noise) && noise >= 0)) throw std::invalid_argument("noise: must be >= 0");
}

EncoderModel::EncoderModel(const EncoderConfig& config, double wheel_radius)
    : cfg_(config), r_(wheel_radius), rng_(config.seed) {
  if (cfg_.ticks_per_rev > 0) metres_per_tick_ = 2.0 * std::numbers::pi * r_ / cfg_.ticks_per_rev;
}

double EncoderModel::quantise(double true_total, std::int64_t& ticks) {
  if (metres_per_tick_ == 0.0) return 0.0;
  const auto now = static_cast<std::int64_t>(std::floor(true_total / metres_per_tick_));
  const double d = static_cast<double>(now - ticks) * metres_per_tick_;
  ticks = now;
  return d;
}

WheelDisplacements EncoderModel::read(double true_right, double true_left) {
  WheelDisplacements m;
  total_r_ += true_right;
  total_l_ += true_left;
  if (metres_per_tick_ > 0) {
    m.right = quantise(total_r_, ticks_r_);
    m.left = quantise(total_l_, ticks_l_);
  } else {
    m.right = true_right;
    m.left = true_left;
  }
  m.right += cfg_.zeta;
  m.left += cfg_.zeta;
  if (cfg_.noise > 0) {
    m.right += cfg_.noise * normal_(rng_);
    m.left += cfg_.noise * normal_(rng_);
  }
  return m;
}

WheelDisplacements wheel_displacements(double distance, double delta_theta, double l) {
  return {distance + l * delta_theta, distance - l * delta_theta};
}

double theorem2_bound(double Ke, double Kz, int N, double zeta, double omega_max,
                      double gamma_prime) {
  return std::sqrt(2.0) * Ke * N * std::abs(zeta) / (Kz * gamma_prime) *
         std::sqrt(Kz * Kz + omega_max * omega_max);
}

}  // namespace testbed::control
