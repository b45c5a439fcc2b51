#include "scenario/config_json.h"

#include "scenario/reader.h"

namespace testbed::scenario {

using nlohmann::json;

// `base` with the keys present in r overridden, validated.
control::Gains parse_gains(const Reader& r, control::Gains g) {
  r.expect_object({"Ke", "Kz", "L"});
  if (auto v = r.get("Ke")) g.Ke = v->number();
  if (auto v = r.get("Kz")) g.Kz = v->number();
  if (auto v = r.get("L")) g.L = v->number();
  r.validated([&] { g.validate(); });
  return g;
}

control::RobotParams parse_robot(const Reader& r) {
  r.expect_object({"m", "J", "eta", "gamma", "l", "r", "max_torque", "max_speed", "max_accel",
                   "max_omega", "max_alpha"});
  control::RobotParams p;
  p.m = r.at("m").number();
  p.J = r.at("J").number();
  p.eta = r.at("eta").number();
  p.gamma = r.at("gamma").number();
  p.l = r.at("l").number();
  p.r = r.at("r").number();
  if (auto v = r.get("max_torque"); v && !v->value().is_null())
    p.max_torque = v->number();  // null: unset
  if (auto v = r.get("max_speed")) p.max_speed = v->number();
  if (auto v = r.get("max_accel")) p.max_accel = v->number();
  if (auto v = r.get("max_omega")) p.max_omega = v->number();
  if (auto v = r.get("max_alpha")) p.max_alpha = v->number();
  r.validated([&] { p.validate(); });
  return p;
}

control::FollowerConfig parse_follower(const Reader& r, const control::Gains& gains) {
  control::FollowerConfig f;
  if (auto v = r.get("offset")) {
    const auto o = v->numbers(2, "[Lxoff, Lyoff]");
    v->element_in("Lxoff", o[0], 0, kMaxOffset, "m");
    v->element_in("Lyoff", o[1], -kMaxOffset, kMaxOffset, "m");
    f.lx_off = o[0];
    f.ly_off = o[1];
  }
  if (auto v = r.get("ly_comp")) {
    const std::string m = v->string();
    if (!control::parse_ly_comp_mode(m, f.ly_comp))
      v->fail("expected 'none', 'exact' or 'smooth' (got " + in_quotes(m) + ")");
  }
  if (auto v = r.get("ly_derivatives")) f.ly_derivatives = v->boolean();
  f.gains = gains;
  if (auto v = r.get("gains")) f.gains = parse_gains(*v, gains);
  r.validated([&] { f.validate(); });
  return f;
}

OdometrySpec parse_odometry(const Reader& r) {
  r.expect_object({"ticks_per_rev", "zeta", "noise", "fix_every", "seed"});
  OdometrySpec o;
  if (auto v = r.get("ticks_per_rev")) o.encoder.ticks_per_rev = v->whole_in(0, kMaxTicksPerRev);
  if (auto v = r.get("zeta"))
    o.encoder.zeta = v->number_in(-kMaxOdometryError, kMaxOdometryError, "m");
  if (auto v = r.get("noise")) o.encoder.noise = v->number_in(0, kMaxOdometryError, "m");
  if (auto v = r.get("fix_every")) o.fix_every = v->whole_in(0, INT_MAX);
  if (auto v = r.get("seed")) {
    if (v->value().is_number_unsigned())
      o.encoder.seed = v->value().get<std::uint64_t>();
    else if (const long long s = v->whole(); s < 0)
      v->fail("must be >= 0 (got " + std::to_string(s) + ")");
    else
      o.encoder.seed = static_cast<std::uint64_t>(s);
  }
  r.validated([&] { o.encoder.validate(); });
  return o;
}

control::RobotParams parse_robot_params(const json& j, const std::string& source) {
  return parse_robot(Reader(j, "", source));
}

json to_json(const control::RobotParams& p) {
  return {{"m", p.m},
          {"J", p.J},
          {"eta", p.eta},
          {"gamma", p.gamma},
          {"l", p.l},
          {"r", p.r},
          {"max_torque", p.max_torque ? json(*p.max_torque) : json()},
          {"max_speed", p.max_speed},
          {"max_accel", p.max_accel},
          {"max_omega", p.max_omega},
          {"max_alpha", p.max_alpha}};
}

control::RobotParams load_robot_file(const std::string& path) {
  json j;
  try {
    j = json::parse(read_text(path));
  } catch (const json::exception& e) {
    throw ScenarioError(path, "", std::string("invalid JSON: ") + e.what());
  }
  return parse_robot_params(j, path);
}

json to_json(const control::Gains& g) { return {{"Ke", g.Ke}, {"Kz", g.Kz}, {"L", g.L}}; }

control::Gains parse_gains(const json& j, const std::string& source, const control::Gains& base) {
  return parse_gains(Reader(j, "", source), base);
}

json to_json(const control::FollowerConfig& f) {
  return {{"offset", {f.lx_off, f.ly_off}},
          {"ly_comp", control::to_string(f.ly_comp)},
          {"ly_derivatives", f.ly_derivatives},
          {"gains", to_json(f.gains)}};
}

control::FollowerConfig parse_follower(const json& j, const std::string& source,
                                       const control::Gains& gains) {
  const Reader r(j, "", source);
  r.expect_object({"offset", "ly_comp", "ly_derivatives", "gains"});
  return parse_follower(r, gains);
}

json to_json(const OdometrySpec& o) {
  return {{"ticks_per_rev", o.encoder.ticks_per_rev},
          {"zeta", o.encoder.zeta},
          {"noise", o.encoder.noise},
          {"fix_every", o.fix_every},
          {"seed", o.encoder.seed}};
}

OdometrySpec parse_odometry(const json& j, const std::string& source) {
  return parse_odometry(Reader(j, "", source));
}

}  // namespace testbed::scenario
