#include "db/identify.h"

#include <cmath>
#include <optional>

namespace testbed::db {
namespace {

using nlohmann::json;

std::optional<double> number_in(const json& j, const char* key) {
  if (j.is_object() && j.contains(key) && j[key].is_number()) return j[key].get<double>();
  return std::nullopt;
}

json estimate_json(const ParameterEstimate& p, bool identified) {
  json j = {{"unit", p.unit}, {"stored", p.stored ? json(*p.stored) : json()}};
  j["estimate"] = identified ? json(p.value) : json();
  j["ci95"] = identified ? json::array({p.ci_low, p.ci_high}) : json();
  j["relative_ci"] = identified ? json(p.relative_ci()) : json();
  j["relative_error"] =
      identified && p.stored && *p.stored != 0 ? json(p.value / *p.stored - 1) : json();
  return j;
}

json finite_or_null(double v) { return std::isfinite(v) ? json(v) : json(); }

json equation_json(const EquationFit& f) {
  return {{"identified", f.identified},
          {"problems", f.problems},
          {"windows", f.windows},
          {"unresolved_windows", f.unresolved},
          {"residual_rms", f.identified ? json(f.residual_rms) : json()},
          {"r2", f.identified ? json(f.r2) : json()},
          {"condition", finite_or_null(f.condition)},
          {"input_std", f.input_std},
          {"input_rms", f.input_rms},
          {"speed_std", f.speed_std}};
}

}  // namespace

Identification identify_agent(const Store& store, const ExperimentRecord& e,
                              const AgentRecord& agent, IdentifyOptions o) {
  const json params = json::parse(agent.params, nullptr, false);
  const std::optional<double> l = number_in(params, "l"), r = number_in(params, "r");
  const bool torques = l && r && *l > 0 && *r > 0;
  if (o.control_period <= 0) {
    const json sc = json::parse(e.scenario, nullptr, false);
    if (sc.is_object()) {
      const double rate = number_in(sc, "control_rate").value_or(100);
      if (rate > 0) o.control_period = 1 / rate;
    }
  }
  std::vector<IdentSample> samples;
  SampleFilter filter{agent.agent, o.from, o.to};
  SampleCursor c = store.samples(e.id, filter);
  SampleRecord x;
  while (c.next(x)) {
    IdentSample p{x.t,  x.v,  x.omega,
                  x.u1, x.u2, x.mode == "running" || x.mode == "holding" || x.mode == "rejoining"};
    if (torques) p.u1 = (x.tau_r + x.tau_l) / *r, p.u2 = *l * (x.tau_r - x.tau_l) / *r;
    samples.push_back(p);
  }
  Identification id = identify::identify(samples, o);
  id.input = torques ? "torques" : "u";
  id.linear.inertia.stored = number_in(params, "m");
  id.linear.friction.stored = number_in(params, "eta");
  id.angular.inertia.stored = number_in(params, "J");
  id.angular.friction.stored = number_in(params, "gamma");
  return id;
}

json to_json(const Identification& id) {
  json params = json::object();
  for (const EquationFit* f : {&id.linear, &id.angular}) {
    params[f->inertia.name] = estimate_json(f->inertia, f->identified);
    params[f->friction.name] = estimate_json(f->friction, f->identified);
  }
  return {
      {"identified", id.ok()},
      {"message", id.message()},
      {"samples", id.samples},
      {"from", id.t0},
      {"to", id.t1},
      {"sample_period", id.sample_period},
      {"window", id.window},
      {"hold", to_string(id.hold)},
      {"input", id.input},
      {"equations", {{"linear", equation_json(id.linear)}, {"angular", equation_json(id.angular)}}},
      {"parameters", params}};
}

json identified_robot(const Identification& id, const std::string& stored_params) {
  json out = json::parse(stored_params, nullptr, false);
  if (!out.is_object()) out = json::object();
  out["m"] = id.linear.inertia.value;
  out["eta"] = id.linear.friction.value;
  out["J"] = id.angular.inertia.value;
  out["gamma"] = id.angular.friction.value;
  if (out.contains("max_torque") && out["max_torque"].is_null()) out.erase("max_torque");
  return out;
}

}  // namespace testbed::db
