// Statistics of a stored experiment (testbed-db stats, GET /api/experiments/N/stats).
#pragma once

#include <nlohmann/json.hpp>

#include "db/store.h"

namespace testbed::db {

inline constexpr double kSettledError = 0.05;  // |e| [m] below which an agent counts as settled

// Per agent: RMS and max |e| after settling, the settling time (the last t with
// |e| > 0.05 m), max |τ| and time at the torque limit, packet loss %, input latency
// p50/p99, control overruns; for the experiment: the minimum distance between any two
// robots (true poses where simulated; robots compared within one sample period).
// The error statistics use only the samples that carry a tracking error (the law ran on
// data: running or holding, live on an input; finite): `error_samples` of `samples`. With
// none, `settled`, `settling_time` and `final_error` are null and `no_data` says why:
// no statistic claims settled on no data.
// Returns null if the experiment does not exist.
nlohmann::json experiment_stats(const Store& store, std::int64_t id);

// Two experiments' stats side by side, per agent id present in either.
nlohmann::json compare_stats(const nlohmann::json& a, const nlohmann::json& b);

}  // namespace testbed::db
