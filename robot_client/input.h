// The newest leader information a daemon has, and its extrapolation to the loop's time.
#pragma once

#include <cstdint>

#include "control/controller.h"
#include "protocol/messages.h"

namespace testbed::robot {

// How long a robot leader's reported accelerations are extrapolated [s]; the agent uses its
// hold_timeout, which has this default.
inline constexpr double kRateHorizon = 0.25;

enum class InputKind : std::uint8_t { kNone = 0, kReference = 1, kLeader = 2 };

// Trivially copyable: handed from the network thread to the control thread in a SeqlockBox.
struct InputSample {
  InputKind kind = InputKind::kNone;
  std::uint32_t experiment = 0;
  std::uint32_t seq = 0;          // header seq of the datagram
  std::int64_t arrival_ns = 0;    // daemon monotonic clock
  protocol::Reference reference;  // kind == kReference
  protocol::LeaderState leader;   // kind == kLeader
  double t() const { return kind == InputKind::kLeader ? leader.t : reference.t; }
};

// The leader at experiment time t, extrapolated from the sample with its derivatives:
// a reference along its path (its Vd and ωd to second order, the heading and position
// integrated from them; a Taylor expansion to third order below 1 mm/s, where the heading
// is not defined), a robot leader by integrating the unicycle at its reported
// accelerations, held for rate_horizon at most (then at the speed and turn rate reached:
// a robot's accelerations change within a fraction of a second). t may be before the
// sample's time, too.
control::LeaderInfo extrapolate(const InputSample& in, double t,
                                double rate_horizon = kRateHorizon);

// Same-tick leader data (issue 12.4, docs/control.md Finding 5). Offline, a follower computes
// its tick at t from its leader's state and input of the same tick t; live, every daemon ticks
// at the same instants, so a follower that does not wait has its leader's state of the tick
// before at best, and that one tick of lag is amplified along a chain of leaders (50 agents at
// 20 Hz: |e| 5e8 m). So a follower of a robot that keeps up waits, at most kLeaderWait control
// periods past its tick's deadline, for its leader's STATE of the tick (the server has each
// leader report every tick), and extrapolates what it has if that does not come in time. A
// deep chain on a loaded machine runs its tail that late in wall time, ticks back to back to
// catch up, and stays on the offline order in experiment time.
inline constexpr double kLeaderWait = 4;  // [control periods]

// Whether the follower of a robot, about to compute its tick at experiment time t at
// control_rate [Hz] in experiment `experiment`, should wait for newer leader data than
// `newest`: it is its experiment's, older than this tick (a half-period margin for the time
// stamps' rounding) and no older than kLeaderWait periods (a leader that keeps up; not one
// that is lost or a link slower than the wait, whose data is extrapolated at once, as before).
// Nothing of this experiment yet: no wait (the leader is not started).
bool awaits_leader_tick(const InputSample& newest, std::uint32_t experiment, double t,
                        int control_rate);

}  // namespace testbed::robot
