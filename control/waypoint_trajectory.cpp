// Natural quintic interpolating spline through timed waypoints.
//
// Unknowns are the first and second derivatives (m_i, a_i) at every knot. Each segment is
// the quintic Hermite interpolant of (value, m, a) at its two ends, so the spline is C² by
// construction. Continuity of p‴ and p⁗ at the n − 2 interior knots plus p‴ = p⁗ = 0 at
// both ends give 2n equations in the 2n unknowns: a block-tridiagonal (2×2 blocks, band
// width 7) system, the same matrix for x and y. It is solved once, for both coordinates,
// with Eigen::SparseLU (COLAMD ordering): O(n) fill and time for this band structure.
//
// With 2 points the natural quintic is not unique (every quadratic through both points has
// p‴ = p⁗ = 0), so that case is the straight line at constant speed. From 3 points on the
// system is nonsingular (the natural spline of degree 5 is the unique minimiser of ∫ p‴²).
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <Eigen/SparseLU>
#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "control/trajectory.h"

namespace testbed::control {
namespace {

using Coeffs = std::array<double, 6>;

// One of p‴(0), p⁗(0), p‴(h), p⁗(h) of a quintic Hermite segment of length h, as a linear
// form: k · (m0, a0, m1, a1) + delta · (y1 − y0).
struct EndRow {
  std::array<double, 4> k;
  double delta;
};

std::array<EndRow, 4> end_rows(double h) {
  const double h2 = h * h, h3 = h2 * h, h4 = h3 * h;
  return {{
      {{-36 / h2, -9 / h, -24 / h2, 3 / h}, 60 / h3},         // p‴(0)
      {{192 / h3, 36 / h2, 168 / h3, -24 / h2}, -360 / h4},   // p⁗(0)
      {{-24 / h2, -3 / h, -36 / h2, 9 / h}, 60 / h3},         // p‴(h)
      {{-168 / h3, -24 / h2, -192 / h3, 36 / h2}, 360 / h4},  // p⁗(h)
  }};
}

// Coefficients in τ = t − t0 of the quintic with value, slope, second derivative
// (y0, m0, a0) at τ = 0 and (y1, m1, a1) at τ = h.
Coeffs hermite(double h, double y0, double m0, double a0, double y1, double m1, double a1) {
  const double A = y1 - y0 - m0 * h - 0.5 * a0 * h * h;
  const double B = (m1 - m0 - a0 * h) * h;
  const double C = (a1 - a0) * h * h;
  const double h3 = h * h * h;
  return {y0,
          m0,
          0.5 * a0,
          (20 * A - 8 * B + C) / (2 * h3),
          (-15 * A + 7 * B - C) / (h3 * h),
          (6 * A - 3 * B + 0.5 * C) / (h3 * h * h)};
}

// Matrix and right-hand sides (x, y columns) of the continuity / end-condition system.
// Row 2i + r is the jump of the (3 + r)-th derivative at knot i, with the missing
// neighbour taken as 0 at the two ends; column 2j is m_j, 2j + 1 is a_j.
void assemble(std::span<const Waypoint> pts, Eigen::SparseMatrix<double>& A,
              Eigen::MatrixX2d& rhs) {
  const Eigen::Index n = static_cast<Eigen::Index>(pts.size());
  std::vector<Eigen::Triplet<double>> tri;
  tri.reserve(static_cast<std::size_t>(32 * (n - 1)));
  rhs = Eigen::MatrixX2d::Zero(2 * n, 2);
  for (Eigen::Index j = 0; j + 1 < n; ++j) {
    const Waypoint& w0 = pts[static_cast<std::size_t>(j)];
    const Waypoint& w1 = pts[static_cast<std::size_t>(j + 1)];
    const auto rows = end_rows(w1.t - w0.t);
    for (int e = 0; e < 4; ++e) {
      const Eigen::Index row = e < 2 ? 2 * j + e : 2 * (j + 1) + (e - 2);
      const double sign = e < 2 ? -1.0 : 1.0;  // left limit minus right limit
      for (int c = 0; c < 4; ++c) tri.emplace_back(row, 2 * j + c, sign * rows[e].k[c]);
      rhs(row, 0) -= sign * rows[e].delta * (w1.x - w0.x);
      rhs(row, 1) -= sign * rows[e].delta * (w1.y - w0.y);
    }
  }
  A.resize(2 * n, 2 * n);
  A.setFromTriplets(tri.begin(), tri.end());
}

// Knot derivatives (m_i, a_i) for x (column 0) and y (column 1), rows 2i and 2i + 1.
Eigen::MatrixX2d solve_knot_derivatives(std::span<const Waypoint> pts) {
  Eigen::SparseMatrix<double> A;
  Eigen::MatrixX2d rhs;
  assemble(pts, A, rhs);
  Eigen::SparseLU<Eigen::SparseMatrix<double>, Eigen::COLAMDOrdering<int>> lu;
  lu.compute(A);
  Eigen::MatrixX2d u;
  if (lu.info() == Eigen::Success) u = lu.solve(rhs);
  if (lu.info() != Eigen::Success || !u.allFinite())
    throw std::invalid_argument(
        "points: the spline system is numerically singular (waypoint times too close?)");
  return u;
}

// Taylor coefficients at τ of Σ c_k τ^k (b_d = p^(d)(τ) / d!), by repeated Horner division.
Coeffs taylor_at(Coeffs b, double tau) {
  for (int i = 0; i < 5; ++i)
    for (int k = 4; k >= i; --k) b[k] += tau * b[k + 1];
  return b;
}

std::string num(double v) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), r.ptr);
}

}  // namespace

void validate_waypoints(std::span<const Waypoint> points) {
  if (points.size() < 2)
    throw std::invalid_argument("points: need at least 2 waypoints (got " +
                                std::to_string(points.size()) + ")");
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Waypoint& w = points[i];
    const std::string where = "points[" + std::to_string(i) + "]: ";
    if (!std::isfinite(w.t) || !std::isfinite(w.x) || !std::isfinite(w.y))
      throw std::invalid_argument(where + "values must be finite");
    if (i > 0 && !(w.t > points[i - 1].t))
      throw std::invalid_argument(where + "time must be greater than the previous one (got " +
                                  num(w.t) + " after " + num(points[i - 1].t) + ")");
  }
}

WaypointTrajectory::WaypointTrajectory(std::span<const Waypoint> points) {
  validate_waypoints(points);
  const std::size_t n = points.size();
  for (const Waypoint& w : points) t_.push_back(w.t);
  if (n == 2) {  // straight line at constant speed
    const double h = t_[1] - t_[0];
    const Waypoint &a = points[0], &b = points[1];
    cx_.push_back({a.x, (b.x - a.x) / h, 0, 0, 0, 0});
    cy_.push_back({a.y, (b.y - a.y) / h, 0, 0, 0, 0});
    return;
  }
  const Eigen::MatrixX2d u = solve_knot_derivatives(points);
  for (std::size_t j = 0; j + 1 < n; ++j) {
    const auto r = static_cast<Eigen::Index>(2 * j);
    const double h = t_[j + 1] - t_[j];
    const Waypoint &a = points[j], &b = points[j + 1];
    cx_.push_back(hermite(h, a.x, u(r, 0), u(r + 1, 0), b.x, u(r + 2, 0), u(r + 3, 0)));
    cy_.push_back(hermite(h, a.y, u(r, 1), u(r + 1, 1), b.y, u(r + 2, 1), u(r + 3, 1)));
  }
}

ReferenceSample WaypointTrajectory::sample(double t) const {
  // Segment j covers [t_j, t_{j+1}); outside [t0, tn] the end pieces are extended.
  const auto it = std::upper_bound(t_.begin(), t_.end(), t);
  const std::ptrdiff_t last = static_cast<std::ptrdiff_t>(cx_.size()) - 1;
  const std::ptrdiff_t j = std::clamp<std::ptrdiff_t>(it - t_.begin() - 1, 0, last);
  const auto ju = static_cast<std::size_t>(j);
  const double tau = t - t_[ju];
  const Coeffs bx = taylor_at(cx_[ju], tau), by = taylor_at(cy_[ju], tau);
  ReferenceSample s;
  s.t = t;
  s.p = {bx[0], by[0]};
  s.dp = {bx[1], by[1]};
  s.ddp = {2 * bx[2], 2 * by[2]};
  s.d3p = {6 * bx[3], 6 * by[3]};
  s.d4p = {24 * bx[4], 24 * by[4]};
  return s;
}

}  // namespace testbed::control
