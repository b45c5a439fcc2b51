#include "robot_client/clock_sync.h"

#include <algorithm>

namespace testbed::robot {

void ClockSync::add(std::int64_t t1, std::int64_t t2, std::int64_t t3, std::int64_t t4) {
  const std::int64_t rtt = std::max<std::int64_t>(0, (t4 - t1) - (t3 - t2));
  const std::int64_t offset = ((t2 - t1) + (t3 - t4)) / 2;
  samples_[static_cast<std::size_t>(next_)] = {rtt, offset};
  next_ = (next_ + 1) % kWindow;
  n_ = std::min(n_ + 1, kWindow);
}

const ClockSync::Sample& ClockSync::best() const {
  const Sample* b = &samples_[0];
  for (int i = 1; i < n_; ++i)
    if (samples_[static_cast<std::size_t>(i)].rtt < b->rtt) b = &samples_[static_cast<std::size_t>(i)];
  return *b;
}

std::int64_t ClockSync::rtt_ns() const { return n_ ? best().rtt : 0; }
std::int64_t ClockSync::offset_ns() const { return n_ ? best().offset : 0; }

}  // namespace testbed::robot
