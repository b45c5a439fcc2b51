#include "control/plant.h"

#include <cmath>

namespace testbed::control {

BodyInputs to_inputs(const RobotParams& p, const WheelTorques& tau) {
  return {(tau.right + tau.left) / p.r, p.l * (tau.right - tau.left) / p.r};
}

WheelTorques to_torques(const RobotParams& p, const BodyInputs& u) {
  const double k = p.r / 2.0;
  return {k * (u.u1 + u.u2 / p.l), k * (u.u1 - u.u2 / p.l)};
}

double linear_acceleration(const RobotParams& p, double v, double u1) {
  return (-p.eta * v + u1) / p.m;
}

double angular_acceleration(const RobotParams& p, double omega, double u2) {
  return (-p.gamma * omega + u2) / p.J;
}

RobotState derivative(const RobotParams& p, const RobotState& s, const BodyInputs& u) {
  return {s.v * std::cos(s.theta), s.v * std::sin(s.theta), s.omega,
          linear_acceleration(p, s.v, u.u1), angular_acceleration(p, s.omega, u.u2)};
}

namespace {
RobotState axpy(const RobotState& s, double h, const RobotState& d) {
  return {s.x + h * d.x, s.y + h * d.y, s.theta + h * d.theta, s.v + h * d.v,
          s.omega + h * d.omega};
}
}  // namespace

RobotState rk4_step(const RobotParams& p, const RobotState& s, const BodyInputs& u, double dt,
                    double* distance) {
  const RobotState k1 = derivative(p, s, u);
  const RobotState k2 = derivative(p, axpy(s, dt / 2, k1), u);
  const RobotState k3 = derivative(p, axpy(s, dt / 2, k2), u);
  const RobotState k4 = derivative(p, axpy(s, dt, k3), u);
  RobotState n;
  n.x = s.x + dt / 6 * (k1.x + 2 * k2.x + 2 * k3.x + k4.x);
  n.y = s.y + dt / 6 * (k1.y + 2 * k2.y + 2 * k3.y + k4.y);
  n.theta = s.theta + dt / 6 * (k1.theta + 2 * k2.theta + 2 * k3.theta + k4.theta);
  n.v = s.v + dt / 6 * (k1.v + 2 * k2.v + 2 * k3.v + k4.v);
  n.omega = s.omega + dt / 6 * (k1.omega + 2 * k2.omega + 2 * k3.omega + k4.omega);
  // ds/dt = v, and the stage values of v are s.v, s.v + dt/2 k1.v, ...
  if (distance)
    *distance =
        dt / 6 * (s.v + 2 * (s.v + dt / 2 * k1.v) + 2 * (s.v + dt / 2 * k2.v) + (s.v + dt * k3.v));
  return n;
}

}  // namespace testbed::control
