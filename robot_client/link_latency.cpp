#include "robot_client/link_latency.h"

#include <algorithm>
#include <cmath>

namespace testbed::robot {

void LinkLatency::reset() {
  id_.fill(-1);
  value_ = 0;
}

void LinkLatency::arrived(double t, double age) {
  const long b = static_cast<long>(std::floor(t / kBucket));
  const auto i = static_cast<std::size_t>(((b % kBuckets) + kBuckets) % kBuckets);
  if (id_[i] != b) {
    id_[i] = b;
    min_[i] = age;
  } else {
    min_[i] = std::min(min_[i], age);
  }
  value_ = age;
  for (std::size_t j = 0; j < id_.size(); ++j)
    if (id_[j] >= 0 && id_[j] > b - kBuckets) value_ = std::min(value_, min_[j]);
}

}  // namespace testbed::robot
