// The newest leader information a daemon has, and its extrapolation to the loop's time.
#pragma once

#include <cstdint>

#include "control/controller.h"
#include "protocol/messages.h"

namespace testbed::robot {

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
// a reference by its Taylor expansion to third order, a robot leader by integrating the
// unicycle at its reported accelerations.
control::LeaderInfo extrapolate(const InputSample& in, double t);

}  // namespace testbed::robot
