// The HTTP admission policy (http_admission.h): no IO, no clock of its own.
#include "server/http_admission.h"

#include <algorithm>
#include <tuple>

namespace testbed::server {
namespace {

bool evictable(ConnectionPhase p) { return p != ConnectionPhase::kBusy; }

// The connection to evict among those `pick` selects: an ordinary one before a reserved
// one (the new connection takes the victim's slot, and an ordinary slot serves anything),
// then overdue first, then closing ones (already answered), then the one whose phase
// began first. Nullptr if none may go.
template <class Pick>
const ConnectionView* victim(const AdmissionLimits& limits, AdmissionClock::time_point now,
                             std::span<const ConnectionView> open, Pick pick) {
  const ConnectionView* best = nullptr;
  auto rank = [&](const ConnectionView& c) {
    return std::make_tuple(c.reserved, now < phase_deadline(limits, c.phase, c.since),
                           c.phase != ConnectionPhase::kClosing, c.since, c.id);
  };
  for (const ConnectionView& c : open) {
    if (!evictable(c.phase) || !pick(c)) continue;
    if (best == nullptr || rank(c) < rank(*best)) best = &c;
  }
  return best;
}

Admission accept(const ConnectionView* evicted, bool reserved) {
  Admission a;
  a.verdict = Admission::Verdict::kAccept;
  if (evicted != nullptr) a.evict = evicted->id;
  a.reserved = evicted != nullptr ? evicted->reserved : reserved;  // takes the victim's slot
  return a;
}

Admission refuse(const char* reason) {
  Admission a;
  a.reason = reason;
  return a;
}

}  // namespace

const char* to_string(ConnectionPhase p) {
  switch (p) {
    case ConnectionPhase::kReading:
      return "reading";
    case ConnectionPhase::kIdle:
      return "idle";
    case ConnectionPhase::kBusy:
      return "busy";
    case ConnectionPhase::kClosing:
      return "closing";
  }
  return "?";
}

AdmissionClock::time_point phase_deadline(const AdmissionLimits& limits, ConnectionPhase phase,
                                          AdmissionClock::time_point since) {
  switch (phase) {
    case ConnectionPhase::kReading:
      return since + limits.header_timeout;
    case ConnectionPhase::kClosing:
      return since + limits.linger;
    case ConnectionPhase::kIdle:
    case ConnectionPhase::kBusy:
      break;
  }
  return since + limits.idle_timeout;
}

Admission admit(const AdmissionLimits& limits, AdmissionClock::time_point now,
                std::string_view peer, std::span<const ConnectionView> open) {
  const auto reserved = static_cast<std::size_t>(
      std::count_if(open.begin(), open.end(), [](const ConnectionView& c) { return c.reserved; }));
  const std::size_t ordinary = open.size() - reserved;
  const bool reserve_free = reserved < limits.reserve && open.size() < limits.max_connections;
  const auto own = static_cast<std::size_t>(std::count_if(
      open.begin(), open.end(), [&](const ConnectionView& c) { return c.peer == peer; }));

  if (own >= limits.max_per_peer) {  // this peer's oldest idle or reading connection goes
    if (const ConnectionView* v =
            victim(limits, now, open, [&](const ConnectionView& c) { return c.peer == peer; }))
      return accept(v, false);
    return reserve_free ? accept(nullptr, true) : refuse("peer_limit");
  }
  if (ordinary + limits.reserve < limits.max_connections) return accept(nullptr, false);
  if (const ConnectionView* v =
          victim(limits, now, open, [](const ConnectionView&) { return true; }))
    return accept(v, false);
  return reserve_free ? accept(nullptr, true) : refuse("full");
}

}  // namespace testbed::server
