#include "scenario/scenario.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "common/check.h"
#include "scenario/reader.h"

namespace testbed::scenario {
namespace {

using nlohmann::json;

void parse_timing(const Reader& r, Scenario& s) {
  s.name = r.at("name").string();
  const Reader dur = r.at("duration");
  s.duration = dur.positive();
  if (s.duration > kMaxDuration)
    dur.fail("must be <= " + num(kMaxDuration) + " s (got " + num(s.duration) + ")");
  if (auto v = r.get("control_rate")) s.control_rate = v->whole_in(1, kMaxControlRate);
  if (auto v = r.get("substeps")) s.substeps = v->whole_in(1, kMaxSubsteps);
  s.log_rate = 0;
  if (auto v = r.get("log_rate")) {
    s.log_rate = v->whole_in(0, kMaxControlRate);
    if (s.log_rate > 0 && s.control_rate % s.log_rate != 0)
      v->fail("must divide control_rate " + std::to_string(s.control_rate) + " (got " +
              std::to_string(s.log_rate) + ")");
  }
  if (s.log_rate == 0) s.log_rate = s.control_rate;
  for (auto [rate, what] : {std::pair{s.control_rate, "control"}, std::pair{s.log_rate, "log"}}) {
    const double n = s.duration * rate;
    if (std::abs(n - std::round(n)) > 1e-9 * std::max(1.0, n))
      dur.fail(num(s.duration) + " s is not a whole number of " + what + " periods at " +
               std::to_string(rate) + " Hz");
  }
  if (auto v = r.get("stream_rate")) s.stream_rate = v->whole_in(1, kMaxStreamRate);
}

void parse_live(const Reader& r, Scenario& s) {
  if (auto v = r.get("hold_timeout"))
    s.hold_timeout = v->number_in(kMinTimeout, kMaxHoldTimeout, "s");
  if (auto v = r.get("stop_timeout"))
    s.stop_timeout = v->number_in(kMinTimeout, kMaxStopTimeout, "s");
  if (auto v = r.get("divergence_bound")) {
    s.divergence_bound = v->positive();
    if (s.divergence_bound > 1000)
      v->fail("must be <= 1000 m (got " + num(s.divergence_bound) + ")");
  }
  if (s.hold_timeout > s.stop_timeout) {  // one of them is in the file: the defaults agree
    if (auto v = r.get("hold_timeout"))
      v->fail("must be <= stop_timeout " + num(s.stop_timeout) + " s (got " + num(s.hold_timeout) +
              ")");
    r.at("stop_timeout")
        .fail("must be >= hold_timeout " + num(s.hold_timeout) + " s (got " + num(s.stop_timeout) +
              ")");
  }
  if (auto v = r.get("leader_loss")) {
    const std::string p = v->string();
    if (p != "stop" && p != "reference")
      v->fail("expected 'stop' or 'reference' (got " + in_quotes(p) + ")");
    s.leader_loss = p == "stop" ? LeaderLossPolicy::kStop : LeaderLossPolicy::kReference;
  }
}

void parse_robots(const Reader& r, Scenario& s) {
  r.expect_object();
  for (const auto& [name, v] : r.value().items()) {
    const Reader robot = r.child(name);
    if (!valid_name(name)) robot.fail("robot names are 1 to 32 characters from A-Z a-z 0-9 _ -");
    if (control::builtin_robot(name))
      robot.fail(in_quotes(name) + " is a built-in robot; choose another name");
    s.robots[name] = parse_robot(robot);
  }
}

void parse_circle_or_line(const Reader& r, ReferenceSpec& ref) {
  if (ref.type == ReferenceType::kCircle) {
    r.expect_object({"type", "speed", "turn_rate", "start"});
    ref.turn_rate = r.at("turn_rate").number_in(-kMaxTurnRate, kMaxTurnRate, "rad/s");
  } else {
    r.expect_object({"type", "speed", "start"});
  }
  ref.speed = r.at("speed").number_in(0, kMaxSpeed, "m/s");
  if (auto v = r.get("start")) ref.start = v->pose();
}

void parse_lemniscate(const Reader& r, ReferenceSpec& ref) {
  r.expect_object({"type", "a", "c"});
  ref.a = r.at("a").positive_up_to(kMaxPosition, "m");
  const Reader c = r.at("c");
  ref.c = c.positive_up_to(kMaxTurnRate, "rad/s");
  if (ref.a * ref.c > kMaxSpeed)  // its speed peaks at a·c, on the x axis
    c.fail("peak speed a*c = " + num(ref.a * ref.c) + " m/s must be <= " + num(kMaxSpeed) + " m/s");
}

void parse_corner(const Reader& r, double duration, ReferenceSpec& ref) {
  r.expect_object({"type", "corner", "in_heading", "out_heading", "t_corner", "k"});
  if (auto v = r.get("corner")) ref.corner = v->position();
  ref.in_heading = r.at("in_heading").degrees();
  ref.out_heading = r.at("out_heading").degrees();
  ref.t_corner = r.at("t_corner").number_in(0, kMaxDuration, "s");
  ref.k = 0.015625;
  const std::optional<Reader> k = r.get("k");
  if (k) ref.k = k->positive();
  // s(t) = k (t − tc)⁴: the speed 4 k |t − tc|³ peaks at t = 0 or at the end.
  const double far = std::max(ref.t_corner, duration - ref.t_corner);
  const double peak = 4 * ref.k * far * far * far;
  if (peak > kMaxSpeed)
    (k ? *k : r)
        .fail("peak speed 4*k*max(t_corner, duration - t_corner)^3 = " + num(peak) +
              " m/s must be <= " + num(kMaxSpeed) + " m/s");
}

void parse_waypoints(const Reader& r, double duration, ReferenceSpec& ref) {
  r.expect_object({"type", "points"});
  const Reader pts = r.at("points");
  if (!pts.value().is_array()) pts.fail("expected [[t, x, y], ...]");
  for (std::size_t i = 0; i < pts.value().size(); ++i) {
    const Reader pt = pts[i];
    const auto p = pt.numbers(3, "[t, x, y]");
    pt.element_in("t", p[0], 0, kMaxDuration, "s");
    pt.element_in("x", p[1], -kMaxPosition, kMaxPosition, "m");
    pt.element_in("y", p[2], -kMaxPosition, kMaxPosition, "m");
    ref.points.push_back({p[0], p[1], p[2]});
  }
  // Building the spline is the check: beyond validate_waypoints, its system can be singular
  // (times too close for the values), which make_trajectory would only find later.
  std::optional<control::WaypointTrajectory> spline;
  r.validated([&] { spline.emplace(ref.points); });
  // Its speed, at the knots and at kSplineSamplesPerSegment points of every segment.
  for (std::size_t i = 0; i + 1 < ref.points.size(); ++i)
    for (int j = 0; j <= kSplineSamplesPerSegment; ++j) {
      const double t0 = ref.points[i].t, t1 = ref.points[i + 1].t;
      const double speed = spline->sample(t0 + (t1 - t0) * j / kSplineSamplesPerSegment).dp.norm();
      if (!(speed <= kMaxSpeed))
        pts[i + 1].fail("the spline's speed reaches " + num(speed) +
                        " m/s before this point; must be <= " + num(kMaxSpeed) + " m/s");
    }
  if (ref.points.front().t != 0)
    pts[0].fail("first waypoint time must be 0 (got " + num(ref.points.front().t) + ")");
  if (ref.points.back().t < duration)
    pts[ref.points.size() - 1].fail("last waypoint time must be >= duration " + num(duration) +
                                    " s (got " + num(ref.points.back().t) + ")");
}

ReferenceSpec parse_reference(const Reader& r, double duration) {
  r.expect_object();
  ReferenceSpec ref;
  const Reader type = r.at("type");
  const std::string t = type.string();
  if (t == "circle" || t == "line") {
    ref.type = t == "circle" ? ReferenceType::kCircle : ReferenceType::kLine;
    parse_circle_or_line(r, ref);
  } else if (t == "lemniscate") {
    ref.type = ReferenceType::kLemniscate;
    parse_lemniscate(r, ref);
  } else if (t == "corner") {
    ref.type = ReferenceType::kCorner;
    parse_corner(r, duration, ref);
  } else if (t == "waypoints") {
    ref.type = ReferenceType::kWaypoints;
    parse_waypoints(r, duration, ref);
  } else {
    type.fail("expected circle, line, lemniscate, corner or waypoints (got " + in_quotes(t) + ")");
  }
  return ref;
}

control::RobotParams resolve_robot(const Reader& r, const Scenario& s) {
  const std::string name = r.string();
  if (auto it = s.robots.find(name); it != s.robots.end()) return it->second;
  if (auto p = control::builtin_robot(name)) return *p;
  r.fail("unknown robot " + in_quotes(name) + " (not agent1, agent2 or in robots)");
}

std::string parse_id(const Reader& r) {
  const std::string id = r.string();
  if (!valid_name(id))
    r.fail("must be 1 to 32 characters from A-Z a-z 0-9 _ - (got " + in_quotes(id) + ")");
  if (id == "reference") r.fail("'reference' is reserved for the virtual leader");
  return id;
}

AgentSpec parse_agent(const Reader& r, const Scenario& s) {
  r.expect_object({"id", "robot", "leader", "start", "offset", "ly_comp", "ly_derivatives", "gains",
                   "odometry"});
  AgentSpec a;
  a.id = parse_id(r.at("id"));
  const Reader robot = r.at("robot");
  a.params = resolve_robot(robot, s);
  a.robot = robot.string();
  a.leader = r.at("leader").string();
  a.start = r.at("start").pose();
  a.follower = parse_follower(r, s.gains);
  if (auto v = r.get("odometry")) a.odometry = parse_odometry(*v);
  return a;
}

void parse_agents(const Reader& r, Scenario& s) {
  if (!r.value().is_array()) r.fail("expected an array of agents");
  if (r.value().empty()) r.fail("expected at least one agent");
  if (r.value().size() > kMaxAgents)
    r.fail("at most " + std::to_string(kMaxAgents) + " agents (got " +
           std::to_string(r.value().size()) + ")");
  for (std::size_t i = 0; i < r.value().size(); ++i) {
    const Reader agent = r[i];
    AgentSpec a = parse_agent(agent, s);
    if (const int first = s.agent_index(a.id); first >= 0)
      agent.child("id").fail("duplicate id " + in_quotes(a.id) + " (first at agents[" +
                             std::to_string(first) + "])");
    s.agents.push_back(std::move(a));
  }
}

[[noreturn]] void throw_cycle(const std::vector<AgentSpec>& agents,
                              const std::vector<int>& leader_of, std::size_t start,
                              const std::string& source) {
  std::vector<std::size_t> walk{start};  // every agent on it has an unplaced robot leader
  while (std::find(walk.begin(), walk.end(), leader_of[walk.back()]) == walk.end())
    walk.push_back(static_cast<std::size_t>(leader_of[walk.back()]));
  std::vector<std::size_t> cycle(std::find(walk.begin(), walk.end(), leader_of[walk.back()]),
                                 walk.end());
  std::rotate(cycle.begin(), std::min_element(cycle.begin(), cycle.end()), cycle.end());
  std::string text = "leader cycle ";
  for (std::size_t i : cycle) text += agents[i].id + " -> ";
  throw ScenarioError(source, agent_path(cycle.front(), "leader"), text + agents[cycle.front()].id);
}

}  // namespace

ScenarioError::ScenarioError(const std::string& source, const std::string& path,
                             const std::string& message)
    : std::runtime_error(source + ": " + (path.empty() ? "" : path + ": ") + message),
      path_(path),
      detail_(message) {}

std::unique_ptr<control::Trajectory> make_trajectory(const ReferenceSpec& s) {
  switch (s.type) {
    case ReferenceType::kCircle:
      return std::make_unique<control::CircleTrajectory>(s.speed, s.turn_rate, s.start.x, s.start.y,
                                                         s.start.theta);
    case ReferenceType::kLine:
      return std::make_unique<control::LineTrajectory>(s.speed, s.start.x, s.start.y,
                                                       s.start.theta);
    case ReferenceType::kLemniscate:
      return std::make_unique<control::LemniscateTrajectory>(s.a, s.c);
    case ReferenceType::kCorner:
      return std::make_unique<control::CornerTrajectory>(s.corner, s.in_heading, s.out_heading,
                                                         s.t_corner, s.k);
    case ReferenceType::kWaypoints:
      return std::make_unique<control::WaypointTrajectory>(s.points);
  }
  check_failed("s.type", __FILE__, __LINE__, "unknown reference type");
}

std::vector<std::size_t> topological_order(const std::vector<AgentSpec>& agents,
                                           const std::string& source) {
  const std::size_t n = agents.size();
  std::vector<int> leader_of(n, -1);  // -1: the reference
  for (std::size_t i = 0; i < n; ++i) {
    if (agents[i].follows_reference()) continue;
    auto it = std::find_if(agents.begin(), agents.end(),
                           [&](const AgentSpec& a) { return a.id == agents[i].leader; });
    if (it == agents.end())
      throw ScenarioError(source, agent_path(i, "leader"),
                          "unknown leader " + in_quotes(agents[i].leader));
    leader_of[i] = static_cast<int>(it - agents.begin());
  }
  std::vector<bool> placed(n, false);
  std::vector<std::size_t> order;
  while (order.size() < n) {
    std::size_t i = 0;  // the first agent in file order whose leader is placed
    while (i < n && (placed[i] || (leader_of[i] >= 0 && !placed[leader_of[i]]))) ++i;
    if (i == n) {
      const auto first = std::find(placed.begin(), placed.end(), false) - placed.begin();
      throw_cycle(agents, leader_of, static_cast<std::size_t>(first), source);
    }
    placed[i] = true;
    order.push_back(i);
  }
  return order;
}

std::vector<std::size_t> Scenario::evaluation_order() const {
  return topological_order(agents, name);
}

int Scenario::agent_index(const std::string& id) const {
  for (std::size_t i = 0; i < agents.size(); ++i)
    if (agents[i].id == id) return static_cast<int>(i);
  return -1;
}

Scenario parse_scenario(const json& j, const std::string& source) {
  const Reader r(j, "", source);
  if (!j.is_object()) r.fail("expected a JSON object");
  r.expect_object({"name", "duration", "control_rate", "substeps", "log_rate", "stream_rate",
                   "hold_timeout", "stop_timeout", "divergence_bound", "leader_loss", "gains",
                   "robots", "reference", "agents"});
  Scenario s;
  parse_timing(r, s);
  parse_live(r, s);
  if (auto v = r.get("gains")) s.gains = parse_gains(*v, s.gains);
  if (auto v = r.get("robots")) parse_robots(*v, s);
  s.reference = parse_reference(r.at("reference"), s.duration);
  parse_agents(r.at("agents"), s);
  topological_order(s.agents, source);
  s.source_json = j;
  return s;
}

Scenario parse_scenario_text(const std::string& text, const std::string& source) {
  std::vector<std::set<std::string>> keys;  // of each open object, to reject duplicate keys
  auto on_event = [&](int, json::parse_event_t event, json& parsed) {
    if (event == json::parse_event_t::object_start) keys.emplace_back();
    if (event == json::parse_event_t::object_end) keys.pop_back();
    if (event == json::parse_event_t::key && !keys.back().insert(parsed.get<std::string>()).second)
      throw ScenarioError(source, "", "duplicate key " + in_quotes(parsed.get<std::string>()));
    return true;
  };
  json j;
  try {
    j = json::parse(text, on_event);
  } catch (const json::exception& e) {
    throw ScenarioError(source, "", std::string("invalid JSON: ") + e.what());
  }
  return parse_scenario(j, source);
}

Scenario load_scenario_file(const std::string& path) {
  return parse_scenario_text(read_text(path), path);
}

}  // namespace testbed::scenario
