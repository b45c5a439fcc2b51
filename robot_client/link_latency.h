// The latency of a daemon's input stream, in experiment time: the youngest age at which a
// new sample reached the control loop over the last second (a minimum, as the clock
// filter takes the minimum RTT). The hold and stop timeouts judge the data's age beyond
// it, so that a link that is merely slow — time scale 10 makes 40 ms a hop 0.4 s, and a
// robot leader's state crosses two hops — is followed, extrapolating, while a stream that
// stops still stops the robot stop_timeout later. It absorbs a constant error of the
// clock offset too. Ticks of the control loop only: no clock is read here.
#pragma once

#include <array>

namespace testbed::robot {

class LinkLatency {
 public:
  LinkLatency() { reset(); }
  void reset();
  // A new sample, `age` old [s], first seen at experiment time `t` [s].
  void arrived(double t, double age);
  // The minimum age at arrival over the last kWindow [s]; kept while nothing arrives,
  // 0 before the first sample.
  double value() const { return value_; }

  static constexpr double kWindow = 1.0;  // [s]

 private:
  static constexpr int kBuckets = 10;
  static constexpr double kBucket = kWindow / kBuckets;
  std::array<double, kBuckets> min_{};
  std::array<long, kBuckets> id_{};  // the bucket's index floor(t / kBucket); −1: empty
  double value_ = 0;
};

}  // namespace testbed::robot
