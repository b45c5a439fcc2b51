// Controller evaluation and simulator throughput (issue 2). Run:
//   build/bin/bench-control --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// Each figure has a floor measured in the same run: the bare plant RK4 step.
#include <benchmark/benchmark.h>

#include <string>

#include "control/controller.h"
#include "control/plant.h"
#include "control/trajectory.h"
#include "scenario/scenario.h"
#include "sim/outputs.h"
#include "sim/simulator.h"

namespace {

using namespace testbed;

// Floor: one RK4 step of the plant (4 derivative evaluations).
void BM_PlantRk4Step(benchmark::State& st) {
  const auto p = control::agent1_params();
  control::RobotState s{0.3, -1.5, 0.1, 0.2, 0.05};
  const control::BodyInputs u{10, 0.5};
  for (auto _ : st) {
    benchmark::DoNotOptimize(s);
    s = control::rk4_step(p, s, u, 1e-6);
  }
}
BENCHMARK(BM_PlantRk4Step);

control::FollowerConfig follower(control::LyCompMode mode) {
  control::FollowerConfig c;
  c.lx_off = 0.5;
  c.ly_off = 0.8;
  c.ly_comp = mode;
  return c;
}

// One evaluation of the law for a robot leader (the heaviest common case: leader
// information built from the leader's state and input, smooth compensation).
void BM_ComputeControl(benchmark::State& st) {
  const auto p = control::agent1_params();
  const auto cfg = follower(static_cast<control::LyCompMode>(st.range(0)));
  control::RobotState s{0.3, -1.5, 0.1, 0.2, 0.05};
  const control::RobotState leader{1.0, -0.5, 0.2, 0.5, 0.1};
  for (auto _ : st) {
    benchmark::DoNotOptimize(s);
    const auto li = control::leader_from_robot(p, leader, {12, 0.4});
    benchmark::DoNotOptimize(control::compute_control(p, cfg, s, li));
  }
  st.SetLabel(control::to_string(cfg.ly_comp));
}
BENCHMARK(BM_ComputeControl)->Arg(0)->Arg(1)->Arg(2);

// The virtual leader: sample the circle and build the leader information.
void BM_ReferenceCircle(benchmark::State& st) {
  const control::CircleTrajectory c(0.5, 0.1, 0, 0, 0);
  double t = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(control::leader_from_reference(c.sample(t)));
    t += 1e-3;
  }
}
BENCHMARK(BM_ReferenceCircle);

// Simulator throughput: the circle pentagon (4 agents) at 1 kHz with 10 Hz logging into
// CSV rows in memory. Reports agent-steps per second.
void BM_SimulatorCirclePentagon(benchmark::State& st) {
  auto j = scenario::load_scenario_file(std::string(TESTBED_SOURCE_DIR) +
                                        "/scenarios/circle_pentagon.json")
               .source_json;
  j["duration"] = 10.0;
  j["log_rate"] = 10;
  const scenario::Scenario sc = scenario::parse_scenario(j, "bench");
  long agent_steps = 0;
  std::string csv;
  for (auto _ : st) {
    sim::Simulator s(sc);
    csv.clear();
    s.run([&](const sim::AgentTick& k) { sim::append_csv_row(csv, sc.agents[k.agent].id, k); });
    agent_steps += s.tick_count() * static_cast<long>(sc.agents.size());
    benchmark::DoNotOptimize(csv.data());
  }
  st.counters["agent_steps_per_s"] =
      benchmark::Counter(static_cast<double>(agent_steps), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SimulatorCirclePentagon)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
