#include "robot_client/input_filter.h"

namespace testbed::robot {

Freshness InputFilter::take(Stream& s, const InputSample& in, std::uint32_t leader_id) {
  if (s.any && s.seq_known) {
    if (in.seq == s.seq) return Freshness::kDuplicate;
    if (in.seq < s.seq) return Freshness::kStale;
  }
  if (s.any && in.experiment == s.experiment && leader_id == s.leader_id && in.t() <= s.t)
    return in.t() == s.t ? Freshness::kDuplicate : Freshness::kStale;
  s.any = s.seq_known = true;
  s.seq = in.seq;
  s.experiment = in.experiment;
  s.leader_id = leader_id;
  s.t = in.t();
  return Freshness::kFresh;
}

Freshness InputFilter::take(const InputSample& in) {
  if (in.kind == InputKind::kLeader) return take(leader_, in, in.leader.leader_id);
  if (in.kind == InputKind::kReference) return take(reference_, in, 0);
  return Freshness::kStale;
}

void InputFilter::forget_sequence() { reference_.seq_known = leader_.seq_known = false; }

Freshness CommandFilter::take(std::uint32_t seq) {
  if (any_ && seq == seq_) return Freshness::kDuplicate;
  if (any_ && seq < seq_) return Freshness::kStale;
  any_ = true;
  seq_ = seq;
  return Freshness::kFresh;
}

}  // namespace testbed::robot
