// Reading a scenario's JSON: a value and where it sits, so that every error names that
// place ("agents[2].offset: expected [Lxoff, Lyoff]"). Private to scenario/: the rest of the
// tree reads scenarios through scenario.h and config_json.h.
#pragma once

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "control/controller.h"
#include "control/robot_params.h"
#include "scenario/scenario.h"

namespace testbed::scenario {

inline constexpr double kMaxDuration = 1e7;  // [s]; keeps tick counts far from overflow
inline constexpr int kMaxSubsteps = 1000, kMaxStreamRate = 1000;
inline constexpr double kMaxHeading = 360;           // |heading| in a file [degrees]
inline constexpr double kMaxTurnRate = 10;           // |ωd| of a circle, c of a lemniscate [rad/s]
inline constexpr int kMaxTicksPerRev = 1 << 24;      // a 24-bit encoder, the finest made
inline constexpr double kMaxOdometryError = 0.01;    // |zeta|, noise [m per period per wheel]
inline constexpr int kSplineSamplesPerSegment = 16;  // where a waypoint spline's speed is checked
inline constexpr std::size_t kMaxNameLength = 32;
inline constexpr std::size_t kMaxAgents =
    256;  // as many as testbed-server takes daemons (max_robots)

std::string num(double v);                    // shortest text that reads back as v
std::string in_quotes(const std::string& s);  // 'text', escaped so that a message stays one line
bool valid_name(const std::string& s);        // 1 to kMaxNameLength of A-Z a-z 0-9 _ -
std::string range(double lo, double hi, std::string_view unit);  // "lo..hi unit"
std::string agent_path(std::size_t i, const char* field);        // "agents[i].field"
// A file's bytes; ScenarioError "<path>: cannot read file: ..." when it cannot be read.
std::string read_text(const std::string& path);

// A JSON value and where it sits in the scenario; every error names that place.
class Reader {
  using json = nlohmann::json;

 public:
  Reader(const json& j, std::string path, const std::string& source)
      : j_(j), path_(std::move(path)), source_(source) {}

  const json& value() const { return j_; }
  [[noreturn]] void fail(const std::string& detail) const {
    throw ScenarioError(source_, path_, detail);
  }
  // A control:: validate() message "field: detail", reported at "<path>.field".
  [[noreturn]] void fail_field(std::string_view msg) const {
    const auto colon = msg.find(": ");
    if (colon == std::string_view::npos) fail(std::string(msg));
    throw ScenarioError(source_, join(std::string(msg.substr(0, colon))),
                        std::string(msg.substr(colon + 2)));
  }
  template <class F>
  void validated(F&& validate) const {
    try {
      validate();
    } catch (const std::invalid_argument& e) {
      fail_field(e.what());
    }
  }

  // An object; with `allowed`, every key must be one of them.
  void expect_object() const {
    if (!j_.is_object()) fail("expected an object");
  }
  void expect_object(std::initializer_list<std::string_view> allowed) const {
    expect_object();
    for (const auto& [key, v] : j_.items())
      if (std::find(allowed.begin(), allowed.end(), key) == allowed.end())
        child(key).fail("unknown key");
  }
  Reader child(const std::string& key) const {
    return {j_.at(key), join(valid_name(key) ? key : in_quotes(key)), source_};
  }
  std::optional<Reader> get(const std::string& key) const {
    if (!j_.contains(key)) return std::nullopt;
    return child(key);
  }
  Reader at(const std::string& key) const {
    if (!j_.contains(key)) Reader(j_, join(key), source_).fail("required");
    return child(key);
  }
  Reader operator[](std::size_t i) const {
    return {j_.at(i), path_ + "[" + std::to_string(i) + "]", source_};
  }

  double number() const {
    if (!j_.is_number()) fail("expected a number");
    const double v = j_.get<double>();
    if (!std::isfinite(v)) fail("expected a finite number");
    return v;
  }
  double positive() const {
    const double v = number();
    if (!(v > 0)) fail("must be > 0 (got " + num(v) + ")");
    return v;
  }
  double non_negative() const {
    const double v = number();
    if (!(v >= 0)) fail("must be >= 0 (got " + num(v) + ")");
    return v;
  }
  // A number in [lo, hi] (unit for the message).
  double number_in(double lo, double hi, std::string_view unit) const {
    const double v = number();
    if (!(v >= lo && v <= hi)) fail("must be in " + range(lo, hi, unit) + " (got " + num(v) + ")");
    return v;
  }
  // A number > 0 and <= hi.
  double positive_up_to(double hi, std::string_view unit) const {
    const double v = positive();
    if (v > hi)
      fail("must be <= " + num(hi) + (unit.empty() ? "" : " ") + std::string(unit) + " (got " +
           num(v) + ")");
    return v;
  }
  // A heading in degrees within ±kMaxHeading, in radians.
  double degrees() const {
    return number_in(-kMaxHeading, kMaxHeading, "degrees") * std::numbers::pi / 180.0;
  }
  long long whole() const {
    if (j_.is_number_unsigned() && j_.get<std::uint64_t>() > LLONG_MAX) fail("number too large");
    if (j_.is_number_integer()) return j_.get<long long>();
    const double d = j_.is_number_float() ? j_.get<double>() : 0.5;
    if (!(std::isfinite(d) && d == std::floor(d) && std::abs(d) < 9e15))
      fail("expected a whole number");
    return static_cast<long long>(d);
  }
  int whole_in(int lo, int hi) const {
    const long long v = whole();
    if (v < lo || v > hi)
      fail("must be in " + std::to_string(lo) + ".." + std::to_string(hi) + " (got " +
           std::to_string(v) + ")");
    return static_cast<int>(v);
  }
  std::string string() const {
    if (!j_.is_string()) fail("expected a string");
    return j_.get<std::string>();
  }
  bool boolean() const {
    if (!j_.is_boolean()) fail("expected true or false");
    return j_.get<bool>();
  }
  // An array of exactly n numbers, shaped like `shape` ("[x, y]") in messages.
  std::vector<double> numbers(std::size_t n, const char* shape) const {
    if (!j_.is_array() || j_.size() != n) fail(std::string("expected ") + shape);
    std::vector<double> v;
    for (const auto& e : j_) {
      if (!e.is_number() || !std::isfinite(e.get<double>())) fail(std::string("expected ") + shape);
      v.push_back(e.get<double>());
    }
    return v;
  }
  // Element `name` = v of an array read by numbers(), within [lo, hi].
  void element_in(const char* name, double v, double lo, double hi, std::string_view unit) const {
    if (!(v >= lo && v <= hi))
      fail(std::string(name) + " must be in " + range(lo, hi, unit) + " (got " + num(v) + ")");
  }
  // [x, y] within ±kMaxPosition.
  Eigen::Vector2d position() const {
    const auto v = numbers(2, "[x, y]");
    element_in("x", v[0], -kMaxPosition, kMaxPosition, "m");
    element_in("y", v[1], -kMaxPosition, kMaxPosition, "m");
    return {v[0], v[1]};
  }
  control::Pose2 pose() const {
    const auto v = numbers(3, "[x, y, heading_deg]");
    element_in("x", v[0], -kMaxPosition, kMaxPosition, "m");
    element_in("y", v[1], -kMaxPosition, kMaxPosition, "m");
    element_in("heading", v[2], -kMaxHeading, kMaxHeading, "degrees");
    return {v[0], v[1], v[2] * std::numbers::pi / 180.0};
  }

 private:
  std::string join(const std::string& seg) const { return path_.empty() ? seg : path_ + "." + seg; }

  const json& j_;
  std::string path_;
  const std::string& source_;
};

// The parts of a scenario that config_json.h also reads on their own. Each validates what
// it read and throws ScenarioError at r's path.
control::Gains parse_gains(const Reader& r, control::Gains base);  // base, keys of r overridden
control::RobotParams parse_robot(const Reader& r);
// Follower keys of an object (offset, ly_comp, ly_derivatives, gains); the object's other
// keys are not looked at.
control::FollowerConfig parse_follower(const Reader& r, const control::Gains& gains);
OdometrySpec parse_odometry(const Reader& r);

}  // namespace testbed::scenario
