// The impairment model of testbed-netem (the kernel's netem is not available on the lab
// machines): what becomes of one datagram crossing one direction of the proxy — dropped,
// delayed with jitter, duplicated, held back so that later ones overtake it — and timed
// outages. No sockets and no clocks: the caller passes the time in and the model draws
// from its own seeded RNG, so a seed gives the same fate to the same sequence of datagrams.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace testbed::netem {

// The impairments of one direction. Probabilities in [0, 1], times in seconds.
struct Impairment {
  double loss = 0;            // probability that a datagram is dropped
  double delay = 0;           // mean one-way delay [s]
  double jitter = 0;          // the delay is uniform in [delay − jitter, delay + jitter] [s]
  double duplicate = 0;       // probability that a delivered datagram goes out twice
  double reorder = 0;         // probability that a datagram is held back by reorder_gap
  double reorder_gap = 0.01;  // extra delay of a held-back datagram [s]

  // Throws std::invalid_argument naming the field: probabilities outside [0, 1], negative
  // times, jitter > delay (a delay is never negative).
  void validate() const;
  bool none() const {
    return loss == 0 && delay == 0 && jitter == 0 && duplicate == 0 && reorder == 0;
  }
};

// Everything dropped during [start, start + duration) [s of the model's time].
struct Outage {
  double start = 0;
  double duration = 0;
  bool covers(double t) const { return t >= start && t < start + duration; }
};

// What one direction did, since the start.
struct DirectionStats {
  std::uint64_t in = 0;          // datagrams that arrived
  std::uint64_t out = 0;         // copies scheduled to go out (duplicates included)
  std::uint64_t lost = 0;        // dropped by `loss`
  std::uint64_t outage = 0;      // dropped by an outage
  std::uint64_t duplicated = 0;  // datagrams that went out twice
  std::uint64_t reordered = 0;   // datagrams held back by reorder_gap
  std::uint64_t dropped() const { return lost + outage; }
};

// The fate of one datagram: after how long each copy goes out (none: dropped).
struct Fate {
  int copies = 0;        // 0, 1 or 2
  double delay[2] = {};  // [s] after arrival, of copy 0 and copy 1
};

class ImpairmentModel {
 public:
  explicit ImpairmentModel(Impairment imp = {}, std::uint64_t seed = 1);

  // An outage of the model's time [s]; outages may overlap.
  void add_outage(Outage o) { outages_.push_back(o); }
  bool in_outage(double t) const;
  const std::vector<Outage>& outages() const { return outages_; }

  // Decides the fate of a datagram arriving at time t [s] and counts it.
  Fate decide(double t);

  const Impairment& impairment() const { return imp_; }
  const DirectionStats& stats() const { return stats_; }

 private:
  double draw_delay();
  Impairment imp_;
  std::vector<Outage> outages_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> unit_{0.0, 1.0};
  DirectionStats stats_;
};

// "START_S:DURATION_S" (seconds, START_S ≥ 0, DURATION_S > 0); throws
// std::invalid_argument with a message naming what is wrong.
Outage parse_outage(const std::string& text);

}  // namespace testbed::netem
