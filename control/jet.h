// Truncated Taylor series ("jets") for exact derivatives of closed-form trajectories.
//
// A Jet<N> holds the coefficients a_k = f^(k)(t0) / k! for k = 0..N. Arithmetic and the
// elementary functions below propagate them exactly (forward-mode automatic
// differentiation of arbitrary order), so a trajectory written once as a formula in t
// yields its analytic derivatives: no finite differences anywhere.
#pragma once

#include <array>
#include <cmath>

namespace testbed::control {

template <int N>
struct Jet {
  std::array<double, N + 1> a{};  // Taylor coefficients

  static constexpr Jet constant(double c) {
    Jet j;
    j.a[0] = c;
    return j;
  }
  // The independent variable t, expanded at t0.
  static constexpr Jet variable(double t0) {
    Jet j;
    j.a[0] = t0;
    if constexpr (N >= 1) j.a[1] = 1.0;
    return j;
  }
  double value() const { return a[0]; }
  // k-th derivative: k! a_k.
  double derivative(int k) const {
    double f = 1.0;
    for (int i = 2; i <= k; ++i) f *= i;
    return f * a[k];
  }
};

template <int N>
Jet<N> operator+(Jet<N> x, const Jet<N>& y) {
  for (int k = 0; k <= N; ++k) x.a[k] += y.a[k];
  return x;
}
template <int N>
Jet<N> operator-(Jet<N> x, const Jet<N>& y) {
  for (int k = 0; k <= N; ++k) x.a[k] -= y.a[k];
  return x;
}
template <int N>
Jet<N> operator-(Jet<N> x) {
  for (int k = 0; k <= N; ++k) x.a[k] = -x.a[k];
  return x;
}
template <int N>
Jet<N> operator+(Jet<N> x, double c) {
  x.a[0] += c;
  return x;
}
template <int N>
Jet<N> operator+(double c, Jet<N> x) {
  return x + c;
}
template <int N>
Jet<N> operator-(Jet<N> x, double c) {
  x.a[0] -= c;
  return x;
}
template <int N>
Jet<N> operator-(double c, const Jet<N>& x) {
  return -x + c;
}
template <int N>
Jet<N> operator*(Jet<N> x, double c) {
  for (int k = 0; k <= N; ++k) x.a[k] *= c;
  return x;
}
template <int N>
Jet<N> operator*(double c, Jet<N> x) {
  return x * c;
}
template <int N>
Jet<N> operator*(const Jet<N>& x, const Jet<N>& y) {
  Jet<N> r;
  for (int k = 0; k <= N; ++k)
    for (int j = 0; j <= k; ++j) r.a[k] += x.a[j] * y.a[k - j];
  return r;
}
template <int N>
Jet<N> operator/(const Jet<N>& x, const Jet<N>& y) {
  Jet<N> q;
  for (int k = 0; k <= N; ++k) {
    double s = x.a[k];
    for (int j = 1; j <= k; ++j) s -= y.a[j] * q.a[k - j];
    q.a[k] = s / y.a[0];
  }
  return q;
}
template <int N>
Jet<N> operator/(const Jet<N>& x, double c) {
  return x * (1.0 / c);
}
template <int N>
Jet<N> operator/(double c, const Jet<N>& y) {
  return Jet<N>::constant(c) / y;
}

// sin and cos together (their recurrences are coupled).
template <int N>
void sincos(const Jet<N>& u, Jet<N>& s, Jet<N>& c) {
  s = Jet<N>{};
  c = Jet<N>{};
  s.a[0] = std::sin(u.a[0]);
  c.a[0] = std::cos(u.a[0]);
  for (int k = 1; k <= N; ++k) {
    double ss = 0, cc = 0;
    for (int j = 1; j <= k; ++j) {
      ss += j * u.a[j] * c.a[k - j];
      cc -= j * u.a[j] * s.a[k - j];
    }
    s.a[k] = ss / k;
    c.a[k] = cc / k;
  }
}
template <int N>
Jet<N> sin(const Jet<N>& u) {
  Jet<N> s, c;
  sincos(u, s, c);
  return s;
}
template <int N>
Jet<N> cos(const Jet<N>& u) {
  Jet<N> s, c;
  sincos(u, s, c);
  return c;
}
// Requires u.value() > 0.
template <int N>
Jet<N> sqrt(const Jet<N>& u) {
  Jet<N> r;
  r.a[0] = std::sqrt(u.a[0]);
  for (int k = 1; k <= N; ++k) {
    double s = u.a[k];
    for (int j = 1; j < k; ++j) s -= r.a[j] * r.a[k - j];
    r.a[k] = s / (2.0 * r.a[0]);
  }
  return r;
}

}  // namespace testbed::control
