// Identification of a robot's dynamic parameters m, η, J, γ (spec section 1) from a
// stored run (testbed-db identify; method and measured accuracy in docs/database.md).
// The dynamics
//   m v̇ = −η v + u1,   J ω̇ = −γ ω + u2,   u1 = (τr + τl) / r,  u2 = l (τr − τl) / r,
// integrated exactly over a window [t_a, t_b] of logged samples,
//   v_b − v_a = (1/m) ∫u1 dt − (η/m) ∫v dt,   ω_b − ω_a = (1/J) ∫u2 dt − (γ/J) ∫ω dt,
// are linear in θ = (1/m, η/m) and (1/J, γ/J): one row per window. Windows share no
// sample, so white measurement noise on v, ω leaves the rows independent; it enters a
// row's left side only through the two end samples, uncorrelated with ∫v dt. Noise in the
// regressor ∫v dt still biases 1/m and 1/J where ∫u and ∫v are nearly proportional, so
// least squares is refined by instrumental variables (∫v̂ dt, v̂ simulated from u alone).
// 95 % intervals: the IV covariance and the delta method.
//
// Inputs: the input logged at sample k is the one computed at t_k and applied from t_k
// on (the controller computes u from the state it logs, then holds it over its control
// period). If samples come at the control rate, ∫u dt over [t_k, t_k+1] is exactly
// u_k (t_k+1 − t_k) (zero-order hold). If they come slower (log_rate < control_rate,
// or a live daemon's report rate), the inputs between two samples were not logged;
// ∫u dt is then Simpson's rule on the logged u, shifted back by half a control period
// (a held staircase lags the signal it samples by that much), and windows where the
// input moved faster than the samples resolve are left out.
//
// Pure computation on samples given (no IO): db/identify.h reads them from the store.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace testbed::identify {

// One logged instant of one agent, as identification uses it.
struct IdentSample {
  double t = 0;       // [s], strictly increasing within a run
  double v = 0;       // linear speed [m/s]
  double omega = 0;   // angular speed [rad/s]
  double u1 = 0;      // force applied from t on [N]
  double u2 = 0;      // torque applied from t on [N m]
  bool valid = true;  // false: not part of any window (NaN, robot not running)
};

enum class InputHold {
  kAuto,           // zero-order hold if the sample period is the control period, else interpolated
  kZeroOrderHold,  // u_k held over [t_k, t_k+1]
  kInterpolated,   // inputs between samples not logged: Simpson on the samples, lag-corrected
};

struct IdentifyOptions {
  std::optional<double> from, to;  // time window of the run [s], inclusive
  double window = 0.2;             // length of one integration window [s], > 0
  InputHold hold = InputHold::kAuto;
  double control_period = 0;  // the controller's period [s]; 0 = unknown
  // Excitation requirements: below them an equation is reported unidentified.
  int min_windows = 20;               // windows per equation
  double max_relative_ci = 0.2;       // 95 % CI half-width / |estimate|, per parameter
  double max_condition = 1e3;         // condition number of the column-scaled regressor
  double min_input_variation = 1e-3;  // std(u) / rms(u) below this: "nearly constant"

  // Throws std::invalid_argument naming the field.
  void validate() const;
};

struct ParameterEstimate {
  std::string name;                // "m", "eta", "J", "gamma"
  std::string unit;                // "kg", "kg/s", "kg m²", "kg m²/s"
  double value = 0;                // the estimate; meaningful only if its equation is identified
  double ci_low = 0, ci_high = 0;  // 95 % confidence interval
  std::optional<double> stored;    // the value in the agent's stored robot parameters

  double relative_ci() const;  // CI half-width / |value|
};

// One of the two equations (linear: m, η; angular: J, γ).
struct EquationFit {
  std::string name;                   // "linear" | "angular"
  bool identified = false;            // false: the estimates are not to be used
  std::vector<std::string> problems;  // why not, in words (empty if identified)
  int windows = 0;                    // rows of the regression
  int unresolved = 0;       // windows left out: the input moved faster than the samples show
  double residual_rms = 0;  // RMS of the window residuals of Δv [m/s] or Δω [rad/s]
  double r2 = 0;            // coefficient of determination of Δv (Δω)
  double condition = 0;     // of the column-scaled regressor [∫u dt, −∫v dt]
  double input_std = 0, input_rms = 0;  // of u1 [N] or u2 [N m] over the windows
  double speed_std = 0;                 // of v [m/s] or ω [rad/s] over the windows
  ParameterEstimate inertia;            // m or J
  ParameterEstimate friction;           // η or γ
};

struct Identification {
  int samples = 0;           // samples read (in the time window)
  double t0 = 0, t1 = 0;     // first and last sample time [s]
  double sample_period = 0;  // median [s]
  double window = 0;         // window length used [s] (a whole number of sample periods)
  InputHold hold = InputHold::kInterpolated;  // as resolved from kAuto
  std::string input;  // "torques" (u from τr, τl and l, r) or "u" (u1, u2 as logged)
  EquationFit linear, angular;

  bool ok() const { return linear.identified && angular.identified; }
  // "" if both are identified, else "the run has too little excitation to identify ...".
  std::string message() const;
};

// Fits both equations to one agent's samples in time order.
Identification identify(const std::vector<IdentSample>& samples, const IdentifyOptions& options);

const char* to_string(InputHold h);  // "auto", "zoh", "interpolated"

}  // namespace testbed::identify
