// Clock offset and round-trip time to the server from PING/PONG exchanges, with a
// minimum-RTT filter: of the last kWindow exchanges, the one with the smallest RTT
// gives the offset (it was least delayed by queues).
#pragma once

#include <array>
#include <cstdint>

namespace testbed::robot {

class ClockSync {
 public:
  static constexpr int kWindow = 16;
  // t1: PING sent (daemon clock), t2: PING received (server), t3: PONG sent (server),
  // t4: PONG received (daemon). All [ns].
  void add(std::int64_t t1, std::int64_t t2, std::int64_t t3, std::int64_t t4);
  bool valid() const { return n_ > 0; }
  std::int64_t rtt_ns() const;     // of the best sample in the window
  std::int64_t offset_ns() const;  // server clock − daemon clock

 private:
  struct Sample {
    std::int64_t rtt = 0, offset = 0;
  };
  const Sample& best() const;
  std::array<Sample, kWindow> samples_{};
  int n_ = 0, next_ = 0;
};

}  // namespace testbed::robot
