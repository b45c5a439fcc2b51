// Every way a scenario can be wrong gets its one-line message naming the field.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include "scenario/scenario.h"
#include "tests/scenario/scenario_test_util.h"

namespace testbed::scenario {
namespace {

using nlohmann::json;
using namespace testbed::scenario::test;


struct ErrorCase {
  std::vector<Edit> edits;
  std::string message;
};

const std::vector<ErrorCase> kErrorCases = {
    // top level
    {{{"", "[]"}}, "s.json: expected a JSON object"},
    {{{"/foo", "1"}}, "s.json: foo: unknown key"},
    {{{"/bad key", "1"}}, "s.json: 'bad key': unknown key"},
    {{{"/name", "DELETE"}}, "s.json: name: required"},
    {{{"/name", "3"}}, "s.json: name: expected a string"},
    {{{"/duration", "DELETE"}}, "s.json: duration: required"},
    {{{"/duration", R"("10")"}}, "s.json: duration: expected a number"},
    {{{"/duration", "0"}}, "s.json: duration: must be > 0 (got 0)"},
    {{{"/duration", "1e8"}}, "s.json: duration: must be <= 1e+07 s (got 1e+08)"},
    {{{"/duration", "10.005"}},
     "s.json: duration: 10.005 s is not a whole number of control periods at 100 Hz"},
    {{{"/duration", "10.01"}},
     "s.json: duration: 10.01 s is not a whole number of log periods at 50 Hz"},
    {{{"/control_rate", "100.5"}}, "s.json: control_rate: expected a whole number"},
    {{{"/control_rate", R"("100")"}}, "s.json: control_rate: expected a whole number"},
    {{{"/control_rate", "0"}}, "s.json: control_rate: must be in 1..10000 (got 0)"},
    {{{"/control_rate", "100001"}}, "s.json: control_rate: must be in 1..10000 (got 100001)"},
    // (12.7) what travelled as 16 bits: 65 600 ran at 64 Hz, 70 000 at 4 464 Hz, 65 536 as 0
    {{{"/control_rate", "10001"}}, "s.json: control_rate: must be in 1..10000 (got 10001)"},
    {{{"/control_rate", "65536"}}, "s.json: control_rate: must be in 1..10000 (got 65536)"},
    {{{"/control_rate", "65600"}}, "s.json: control_rate: must be in 1..10000 (got 65600)"},
    {{{"/control_rate", "70000"}}, "s.json: control_rate: must be in 1..10000 (got 70000)"},
    {{{"/control_rate", "100000"}}, "s.json: control_rate: must be in 1..10000 (got 100000)"},
    {{{"/substeps", "1001"}}, "s.json: substeps: must be in 1..1000 (got 1001)"},
    {{{"/substeps", "0"}}, "s.json: substeps: must be in 1..1000 (got 0)"},
    {{{"/log_rate", "30"}}, "s.json: log_rate: must divide control_rate 100 (got 30)"},
    {{{"/log_rate", "200"}}, "s.json: log_rate: must divide control_rate 100 (got 200)"},
    {{{"/log_rate", "-1"}}, "s.json: log_rate: must be in 0..10000 (got -1)"},
    {{{"/log_rate", "70000"}}, "s.json: log_rate: must be in 0..10000 (got 70000)"},
    {{{"/stream_rate", "0"}}, "s.json: stream_rate: must be in 1..1000 (got 0)"},
    {{{"/stream_rate", "1001"}}, "s.json: stream_rate: must be in 1..1000 (got 1001)"},
    {{{"/hold_timeout", "-1"}}, "s.json: hold_timeout: must be in 0.001..1 s (got -1)"},
    {{{"/stop_timeout", "0"}}, "s.json: stop_timeout: must be in 0.001..2 s (got 0)"},
    {{{"/hold_timeout", "0.8"}, {"/stop_timeout", "0.5"}},
     "s.json: hold_timeout: must be <= stop_timeout 0.5 s (got 0.8)"},
    {{{"/stop_timeout", "0.1"}}, "s.json: stop_timeout: must be >= hold_timeout 0.25 s (got 0.1)"},
    {{{"/divergence_bound", "0"}}, "s.json: divergence_bound: must be > 0 (got 0)"},
    {{{"/divergence_bound", "1001"}}, "s.json: divergence_bound: must be <= 1000 m (got 1001)"},
    // (12.3) a robot kept driving, "holding", with the server frozen 4 s
    {{{"/stop_timeout", "1e300"}}, "s.json: stop_timeout: must be in 0.001..2 s (got 1e+300)"},
    {{{"/stop_timeout", "2.5"}}, "s.json: stop_timeout: must be in 0.001..2 s (got 2.5)"},
    {{{"/hold_timeout", "1e300"}}, "s.json: hold_timeout: must be in 0.001..1 s (got 1e+300)"},
    {{{"/hold_timeout", "1.5"}, {"/stop_timeout", "2"}},
     "s.json: hold_timeout: must be in 0.001..1 s (got 1.5)"},
    {{{"/hold_timeout", "0.0001"}}, "s.json: hold_timeout: must be in 0.001..1 s (got 1e-04)"},
    {{{"/leader_loss", R"("wait")"}},
     "s.json: leader_loss: expected 'stop' or 'reference' (got 'wait')"},
    {{{"/leader_loss", "1"}}, "s.json: leader_loss: expected a string"},
    // gains
    {{{"/gains", "[]"}}, "s.json: gains: expected an object"},
    {{{"/gains/K", "1"}}, "s.json: gains.K: unknown key"},
    {{{"/gains/Ke", "-1"}}, "s.json: gains.Ke: must be in 0.001..1000 1/s (got -1)"},
    {{{"/gains/Kz", "0"}}, "s.json: gains.Kz: must be in 0.001..1000 1/s (got 0)"},
    // (12.8) finite but absurd
    {{{"/gains/Ke", "1e300"}}, "s.json: gains.Ke: must be in 0.001..1000 1/s (got 1e+300)"},
    {{{"/gains/Kz", "1e300"}}, "s.json: gains.Kz: must be in 0.001..1000 1/s (got 1e+300)"},
    {{{"/gains/Kz", "1001"}}, "s.json: gains.Kz: must be in 0.001..1000 1/s (got 1001)"},
    {{{"/gains/L", "1e-300"}}, "s.json: gains.L: must be in 0.001..10 m (got 1e-300)"},
    {{{"/gains/L", "11"}}, "s.json: gains.L: must be in 0.001..10 m (got 11)"},
    {{{"/gains/L", "true"}}, "s.json: gains.L: expected a number"},
    // robots
    {{{"/robots", "[]"}}, "s.json: robots: expected an object"},
    {{{"/robots/small", "1"}}, "s.json: robots.small: expected an object"},
    {{{"/robots/small/m", "DELETE"}}, "s.json: robots.small.m: required"},
    {{{"/robots/small/m", "-1"}}, "s.json: robots.small.m: must be in 0.01..10000 kg (got -1)"},
    {{{"/robots/small/eta", "-1"}}, "s.json: robots.small.eta: must be in 0..10000 kg/s (got -1)"},
    {{{"/robots/small/max_torque", "0"}},
     "s.json: robots.small.max_torque: must be in 0.001..10000 N m (got 0)"},
    {{{"/robots/small/m", "1e300"}},
     "s.json: robots.small.m: must be in 0.01..10000 kg (got 1e+300)"},
    {{{"/robots/small/m", "0.001"}},
     "s.json: robots.small.m: must be in 0.01..10000 kg (got 0.001)"},
    {{{"/robots/small/J", "1e-300"}},
     "s.json: robots.small.J: must be in 1e-06..10000 kg m^2 (got 1e-300)"},
    {{{"/robots/small/J", "20000"}},
     "s.json: robots.small.J: must be in 1e-06..10000 kg m^2 (got 20000)"},
    {{{"/robots/small/eta", "20000"}},
     "s.json: robots.small.eta: must be in 0..10000 kg/s (got 20000)"},
    {{{"/robots/small/gamma", "-0.1"}},
     "s.json: robots.small.gamma: must be in 0..10000 kg m^2/s (got -0.1)"},
    {{{"/robots/small/gamma", "1e300"}},
     "s.json: robots.small.gamma: must be in 0..10000 kg m^2/s (got 1e+300)"},
    {{{"/robots/small/l", "0.001"}}, "s.json: robots.small.l: must be in 0.005..5 m (got 0.001)"},
    {{{"/robots/small/l", "6"}}, "s.json: robots.small.l: must be in 0.005..5 m (got 6)"},
    {{{"/robots/small/r", "1e-300"}}, "s.json: robots.small.r: must be in 0.001..2 m (got 1e-300)"},
    {{{"/robots/small/r", "3"}}, "s.json: robots.small.r: must be in 0.001..2 m (got 3)"},
    {{{"/robots/small/max_torque", "1e300"}},
     "s.json: robots.small.max_torque: must be in 0.001..10000 N m (got 1e+300)"},
    {{{"/robots/small/mass", "1"}}, "s.json: robots.small.mass: unknown key"},
    {{{"/robots/agent1", R"({"m": 1, "J": 1, "eta": 0, "gamma": 0, "l": 0.2, "r": 0.1})"}},
     "s.json: robots.agent1: 'agent1' is a built-in robot; choose another name"},
    {{{"/robots/my robot", R"({"m": 1, "J": 1, "eta": 0, "gamma": 0, "l": 0.2, "r": 0.1})"}},
     "s.json: robots.'my robot': robot names are 1 to 32 characters from A-Z a-z 0-9 _ -"},
    // reference
    {{{"/reference", "DELETE"}}, "s.json: reference: required"},
    {{{"/reference", "[]"}}, "s.json: reference: expected an object"},
    {{{"/reference/type", "DELETE"}}, "s.json: reference.type: required"},
    {{{"/reference/type", R"("spiral")"}},
     "s.json: reference.type: expected circle, line, lemniscate, corner or waypoints (got "
     "'spiral')"},
    {{{"/reference/turn_rate", "DELETE"}}, "s.json: reference.turn_rate: required"},
    {{{"/reference/speed", "-1"}}, "s.json: reference.speed: must be in 0..20 m/s (got -1)"},
    {{{"/reference/speed", "1e300"}}, "s.json: reference.speed: must be in 0..20 m/s (got 1e+300)"},
    {{{"/reference/speed", "20.5"}}, "s.json: reference.speed: must be in 0..20 m/s (got 20.5)"},
    {{{"/reference/turn_rate", "11"}},
     "s.json: reference.turn_rate: must be in -10..10 rad/s (got 11)"},
    {{{"/reference/turn_rate", "-1e300"}},
     "s.json: reference.turn_rate: must be in -10..10 rad/s (got -1e+300)"},
    {{{"/reference/start", "[1e300, 0, 0]"}},
     "s.json: reference.start: x must be in -10000..10000 m (got 1e+300)"},
    {{{"/reference/start", "[0, -10001, 0]"}},
     "s.json: reference.start: y must be in -10000..10000 m (got -10001)"},
    {{{"/reference/start", "[0, 0, 1e300]"}},
     "s.json: reference.start: heading must be in -360..360 degrees (got 1e+300)"},
    {{{"/reference/a", "1"}}, "s.json: reference.a: unknown key"},
    {{{"/reference/start", "[0, 0]"}}, "s.json: reference.start: expected [x, y, heading_deg]"},
    {{{"/reference/start", R"([0, 0, "90"])"}},
     "s.json: reference.start: expected [x, y, heading_deg]"},
    {{{"/reference/type", R"("line")"}}, "s.json: reference.turn_rate: unknown key"},
    {{{"/reference", kLemniscate}, {"/reference/a", "0"}},
     "s.json: reference.a: must be > 0 (got 0)"},
    {{{"/reference", kLemniscate}, {"/reference/c", "DELETE"}}, "s.json: reference.c: required"},
    {{{"/reference", kLemniscate}, {"/reference/a", "1e300"}},
     "s.json: reference.a: must be <= 10000 m (got 1e+300)"},
    {{{"/reference", kLemniscate}, {"/reference/c", "11"}},
     "s.json: reference.c: must be <= 10 rad/s (got 11)"},
    {{{"/reference", kLemniscate}, {"/reference/a", "100"}, {"/reference/c", "0.5"}},
     "s.json: reference.c: peak speed a*c = 50 m/s must be <= 20 m/s"},
    {{{"/reference", kLemniscate}, {"/reference/speed", "1"}},
     "s.json: reference.speed: unknown key"},
    {{{"/reference", kCorner}, {"/reference/in_heading", "DELETE"}},
     "s.json: reference.in_heading: required"},
    {{{"/reference", kCorner}, {"/reference/corner", "[1]"}},
     "s.json: reference.corner: expected [x, y]"},
    {{{"/reference", kCorner}, {"/reference/k", "0"}}, "s.json: reference.k: must be > 0 (got 0)"},
    {{{"/reference", kCorner}, {"/reference/t_corner", "-1"}},
     "s.json: reference.t_corner: must be in 0..1e+07 s (got -1)"},
    {{{"/reference", kCorner}, {"/reference/t_corner", "1e300"}},
     "s.json: reference.t_corner: must be in 0..1e+07 s (got 1e+300)"},
    {{{"/reference", kCorner}, {"/reference/k", "1"}},
     "s.json: reference.k: peak speed 4*k*max(t_corner, duration - t_corner)^3 = 864 m/s must be "
     "<= 20 m/s"},
    {{{"/reference", kCorner}, {"/duration", "40"}},
     "s.json: reference: peak speed 4*k*max(t_corner, duration - t_corner)^3 = 2916 m/s must be "
     "<= 20 m/s"},
    {{{"/reference", kCorner}, {"/reference/corner", "[1e300, 0]"}},
     "s.json: reference.corner: x must be in -10000..10000 m (got 1e+300)"},
    {{{"/reference", kCorner}, {"/reference/in_heading", "400"}},
     "s.json: reference.in_heading: must be in -360..360 degrees (got 400)"},
    {{{"/reference", R"({"type": "waypoints"})"}}, "s.json: reference.points: required"},
    {{{"/reference", R"({"type": "waypoints", "points": {}})"}},
     "s.json: reference.points: expected [[t, x, y], ...]"},
    {{{"/reference", R"({"type": "waypoints", "points": [[0, 0, 0], [5, 1]]})"}},
     "s.json: reference.points[1]: expected [t, x, y]"},
    {{{"/reference", R"({"type": "waypoints", "points": [[1, 0, 0], [20, 1, 1]]})"}},
     "s.json: reference.points[0]: first waypoint time must be 0 (got 1)"},
    {{{"/reference", R"({"type": "waypoints", "points": [[0, 0, 0], [5, 1, 1]]})"}},
     "s.json: reference.points[1]: last waypoint time must be >= duration 10 s (got 5)"},
    {{{"/reference", R"({"type": "waypoints", "points": [[0, 0, 0], [10, 1e300, 1]]})"}},
     "s.json: reference.points[1]: x must be in -10000..10000 m (got 1e+300)"},
    {{{"/reference", R"({"type": "waypoints", "points": [[0, 0, 0], [10, 1, -2e4]]})"}},
     "s.json: reference.points[1]: y must be in -10000..10000 m (got -20000)"},
    {{{"/reference", R"({"type": "waypoints", "points": [[0, 0, 0], [1e300, 1, 1]]})"}},
     "s.json: reference.points[1]: t must be in 0..1e+07 s (got 1e+300)"},
    {{{"/reference", R"({"type": "waypoints", "points": [[0, 0, 0], [10, 300, 0]]})"}},
     "s.json: reference.points[1]: the spline's speed reaches 30 m/s before this point; must be "
     "<= 20 m/s"},
    // agents
    {{{"/agents", "DELETE"}}, "s.json: agents: required"},
    {{{"/agents", "{}"}}, "s.json: agents: expected an array of agents"},
    {{{"/agents", "[]"}}, "s.json: agents: expected at least one agent"},
    {{{"/agents/0", "5"}}, "s.json: agents[0]: expected an object"},
    {{{"/agents/0/foo", "1"}}, "s.json: agents[0].foo: unknown key"},
    {{{"/agents/0/id", "DELETE"}}, "s.json: agents[0].id: required"},
    {{{"/agents/0/id", "1"}}, "s.json: agents[0].id: expected a string"},
    {{{"/agents/0/id", R"("a b")"}},
     "s.json: agents[0].id: must be 1 to 32 characters from A-Z a-z 0-9 _ - (got 'a b')"},
    {{{"/agents/0/id", R"("")"}},
     "s.json: agents[0].id: must be 1 to 32 characters from A-Z a-z 0-9 _ - (got '')"},
    {{{"/agents/0/id", R"("a\nb")"}},
     "s.json: agents[0].id: must be 1 to 32 characters from A-Z a-z 0-9 _ - (got 'a\\nb')"},
    {{{"/agents/0/id", R"("abcdefghijklmnopqrstuvwxyz0123456")"}},
     "s.json: agents[0].id: must be 1 to 32 characters from A-Z a-z 0-9 _ - (got "
     "'abcdefghijklmnopqrstuvwxyz0123456')"},
    {{{"/agents/0/id", R"("reference")"}},
     "s.json: agents[0].id: 'reference' is reserved for the virtual leader"},
    {{{"/agents/1/id", R"("a1")"}, {"/agents/1/leader", R"("reference")"}},
     "s.json: agents[1].id: duplicate id 'a1' (first at agents[0])"},
    {{{"/agents/0/robot", "DELETE"}}, "s.json: agents[0].robot: required"},
    {{{"/agents/0/robot", R"("big")"}},
     "s.json: agents[0].robot: unknown robot 'big' (not agent1, agent2 or in robots)"},
    {{{"/agents/0/leader", "DELETE"}}, "s.json: agents[0].leader: required"},
    {{{"/agents/0/leader", "false"}}, "s.json: agents[0].leader: expected a string"},
    {{{"/agents/1/leader", R"("zz")"}}, "s.json: agents[1].leader: unknown leader 'zz'"},
    {{{"/agents/0/leader", R"("a1")"}}, "s.json: agents[0].leader: leader cycle a1 -> a1"},
    {{{"/agents/0/leader", R"("a2")"}}, "s.json: agents[0].leader: leader cycle a1 -> a2 -> a1"},
    {{{"/agents/0/start", "DELETE"}}, "s.json: agents[0].start: required"},
    {{{"/agents/0/start", "[0, 0, 0, 0]"}},
     "s.json: agents[0].start: expected [x, y, heading_deg]"},
    {{{"/agents/0/start", "[1e300, 0, 0]"}},
     "s.json: agents[0].start: x must be in -10000..10000 m (got 1e+300)"},
    {{{"/agents/0/start", "[0, 10000.5, 0]"}},
     "s.json: agents[0].start: y must be in -10000..10000 m (got 10000.5)"},
    {{{"/agents/0/start", "[0, 0, -361]"}},
     "s.json: agents[0].start: heading must be in -360..360 degrees (got -361)"},
    {{{"/agents/1/offset", "[0.5]"}}, "s.json: agents[1].offset: expected [Lxoff, Lyoff]"},
    {{{"/agents/1/offset", R"({"x": 1})"}}, "s.json: agents[1].offset: expected [Lxoff, Lyoff]"},
    {{{"/agents/1/offset", "[-1, 0]"}},
     "s.json: agents[1].offset: Lxoff must be in 0..100 m (got -1)"},
    {{{"/agents/1/offset", "[1e300, 0]"}},
     "s.json: agents[1].offset: Lxoff must be in 0..100 m (got 1e+300)"},
    {{{"/agents/1/offset", "[0.5, 1e300]"}},
     "s.json: agents[1].offset: Lyoff must be in -100..100 m (got 1e+300)"},
    {{{"/agents/1/offset", "[0.5, -101]"}},
     "s.json: agents[1].offset: Lyoff must be in -100..100 m (got -101)"},
    {{{"/agents/0/offset", "[1.5, 0]"}},
     "s.json: agents[0].ly_comp: smooth needs 0 < Lxoff < 0.9 m, the range its fit is valid for; "
     "use exact (got 1.5)"},
    {{{"/agents/0/ly_comp", R"("fancy")"}},
     "s.json: agents[0].ly_comp: expected 'none', 'exact' or 'smooth' (got 'fancy')"},
    {{{"/agents/0/ly_derivatives", "1"}},
     "s.json: agents[0].ly_derivatives: expected true or false"},
    {{{"/agents/0/ly_comp", R"("exact")"}, {"/agents/0/ly_derivatives", "true"}},
     "s.json: agents[0].ly_derivatives: needs ly_comp smooth or none (exact is not "
     "differentiable at |Rc| = Lxoff)"},
    {{{"/agents/1/gains", "1"}}, "s.json: agents[1].gains: expected an object"},
    {{{"/agents/1/gains/Kz", "0"}},
     "s.json: agents[1].gains.Kz: must be in 0.001..1000 1/s (got 0)"},
    {{{"/agents/1/gains/Ke", "1e300"}},
     "s.json: agents[1].gains.Ke: must be in 0.001..1000 1/s (got 1e+300)"},
    {{{"/agents/1/gains/Kp", "1"}}, "s.json: agents[1].gains.Kp: unknown key"},
    {{{"/agents/1/odometry", "[]"}}, "s.json: agents[1].odometry: expected an object"},
    {{{"/agents/1/odometry/bias", "1"}}, "s.json: agents[1].odometry.bias: unknown key"},
    {{{"/agents/1/odometry/zeta", R"("x")"}}, "s.json: agents[1].odometry.zeta: expected a number"},
    {{{"/agents/1/odometry/noise", "-1"}},
     "s.json: agents[1].odometry.noise: must be in 0..0.01 m (got -1)"},
    {{{"/agents/1/odometry/noise", "1e300"}},
     "s.json: agents[1].odometry.noise: must be in 0..0.01 m (got 1e+300)"},
    {{{"/agents/1/odometry/zeta", "1e300"}},
     "s.json: agents[1].odometry.zeta: must be in -0.01..0.01 m (got 1e+300)"},
    {{{"/agents/1/odometry/zeta", "-0.02"}},
     "s.json: agents[1].odometry.zeta: must be in -0.01..0.01 m (got -0.02)"},
    {{{"/agents/1/odometry/ticks_per_rev", "-5"}},
     "s.json: agents[1].odometry.ticks_per_rev: must be in 0..16777216 (got -5)"},
    // (12.9) the message said "must be >= 0"
    {{{"/agents/1/odometry/ticks_per_rev", "4294967295"}},
     "s.json: agents[1].odometry.ticks_per_rev: must be in 0..16777216 (got 4294967295)"},
    {{{"/agents/1/odometry/ticks_per_rev", "16777217"}},
     "s.json: agents[1].odometry.ticks_per_rev: must be in 0..16777216 (got 16777217)"},
    {{{"/agents/1/odometry/fix_every", "4294967295"}},
     "s.json: agents[1].odometry.fix_every: must be in 0..2147483647 (got 4294967295)"},
    {{{"/agents/1/odometry/fix_every", "2147483648"}},
     "s.json: agents[1].odometry.fix_every: must be in 0..2147483647 (got 2147483648)"},
    {{{"/control_rate", "4294967295"}},
     "s.json: control_rate: must be in 1..10000 (got 4294967295)"},
    {{{"/substeps", "4294967296"}}, "s.json: substeps: must be in 1..1000 (got 4294967296)"},
    {{{"/stream_rate", "18446744073709551615"}}, "s.json: stream_rate: number too large"},
    {{{"/agents/1/odometry/ticks_per_rev", "2048.5"}},
     "s.json: agents[1].odometry.ticks_per_rev: expected a whole number"},
    {{{"/agents/1/odometry/fix_every", "-1"}},
     "s.json: agents[1].odometry.fix_every: must be in 0..2147483647 (got -1)"},
    {{{"/agents/1/odometry/seed", "-1"}}, "s.json: agents[1].odometry.seed: must be >= 0 (got -1)"},
    {{{"/agents/1/odometry/seed", "1.5"}},
     "s.json: agents[1].odometry.seed: expected a whole number"},
};

TEST(Scenario, BaseIsValid) { EXPECT_EQ(error_of(base()), "(no error)"); }

TEST(Scenario, EveryValidationErrorHasItsMessage) {
  for (std::size_t i = 0; i < kErrorCases.size(); ++i) {
    const ErrorCase& c = kErrorCases[i];
    SCOPED_TRACE("case " + std::to_string(i) + ": " + c.edits.front().pointer + " = " +
                 c.edits.front().value);
    EXPECT_EQ(error_of(edited(c.edits)), c.message);
  }
}

TEST(Scenario, ErrorCarriesPathAndDetail) {
  try {
    parse_scenario(edited({{"/agents/1/offset", "[0.5]"}}), "s.json");
    FAIL() << "no error";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.path(), "agents[1].offset");
    EXPECT_EQ(e.detail(), "expected [Lxoff, Lyoff]");
  }
  EXPECT_STREQ(ScenarioError("f.json", "", "bad").what(), "f.json: bad");
  EXPECT_STREQ(ScenarioError("f.json", "a.b", "bad").what(), "f.json: a.b: bad");
}

TEST(Scenario, NonFiniteNumberIsRejected) {
  json j = base();
  j["duration"] = std::nan("");
  EXPECT_EQ(error_of(j), "s.json: duration: expected a finite number");
  j = base();
  j["agents"][0]["start"][2] = INFINITY;
  EXPECT_EQ(error_of(j), "s.json: agents[0].start: expected [x, y, heading_deg]");
}

TEST(Scenario, WaypointOrderIsCheckedByValidateWaypoints) {
  json j = base();
  j["reference"] = json::parse(R"({"type": "waypoints", "points": [[0, 0, 0], [0, 1, 1],
                                                                   [10, 2, 2]]})");
  try {
    parse_scenario(j, "s.json");
    FAIL() << "no error";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.path(), "reference.points[1]");
    EXPECT_EQ(std::string(e.what()).rfind("s.json: reference.points[1]: ", 0), 0u) << e.what();
  }
  j["reference"]["points"] = json::parse("[[0, 0, 0]]");
  try {
    parse_scenario(j, "s.json");
    FAIL() << "no error";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.path(), "reference.points");
  }
}

TEST(Scenario, WaypointsParse) {
  json j = base();
  j["reference"] = json::parse(R"({"type": "waypoints", "points": [[0, 0, 0], [5, 1, 1],
                                                                   [10, 2, 0]]})");
  const Scenario s = parse_scenario(j, "s.json");
  EXPECT_EQ(s.reference.type, ReferenceType::kWaypoints);
  ASSERT_EQ(s.reference.points.size(), 3u);
  EXPECT_DOUBLE_EQ(s.reference.points[1].t, 5);
  EXPECT_DOUBLE_EQ(s.reference.points[1].x, 1);
  EXPECT_DOUBLE_EQ(s.reference.points[2].y, 0);
}

TEST(Scenario, JsonSyntaxErrorIsAScenarioError) {
  const std::string e = text_error_of(R"({"name": "x", "duration": })");
  EXPECT_EQ(e.rfind("s.json: invalid JSON: ", 0), 0u) << e;
  EXPECT_NE(e.find("parse error"), std::string::npos) << e;
  EXPECT_NE(e.find("column"), std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  const std::string overflow = text_error_of(R"({"duration": 1e400})");
  EXPECT_EQ(overflow.rfind("s.json: invalid JSON: ", 0), 0u) << overflow;
  EXPECT_EQ(text_error_of(R"({"name": "x", // comment
                              })")
                .rfind("s.json: invalid JSON: ", 0),
            0u);
}

TEST(Scenario, DuplicateKeyIsRejected) {
  EXPECT_EQ(text_error_of(R"({"name": "x", "duration": 1, "duration": 2})"),
            "s.json: duplicate key 'duration'");
  // The same key in sibling objects is fine.
  EXPECT_EQ(text_error_of(base().dump(2)), "(no error)");
}

TEST(Scenario, TextAndFileParse) {
  const Scenario s = parse_scenario_text(kBase, "s.json");
  EXPECT_EQ(s.name, "base");
  EXPECT_EQ(s.source_json, base());
}

TEST(Scenario, UnreadableFile) {
  try {
    load_scenario_file("/nonexistent/x.json");
    FAIL() << "no error";
  } catch (const ScenarioError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/x.json: cannot read file: No such file or directory");
    EXPECT_EQ(e.path(), "");
  }
  try {
    load_scenario_file(TESTBED_SOURCE_DIR "/scenarios");
    FAIL() << "no error";
  } catch (const ScenarioError& e) {
    EXPECT_STREQ(e.what(), TESTBED_SOURCE_DIR "/scenarios: cannot read file: Is a directory");
  }
}

}  // namespace
}  // namespace testbed::scenario
