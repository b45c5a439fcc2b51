#include "server/store_policy.h"

#include "server/experiment.h"

namespace testbed::server {

using nlohmann::json;

StoreReaction StorePolicy::update(const db::StoreHealth& h) {
  StoreReaction r;
  r.failed = ok_ && !h.ok;
  r.recovered = !ok_ && h.ok;
  r.recreated = h.recreated > recreated_;
  ok_ = h.ok;
  recreated_ = h.recreated;
  return r;
}

json store_health_json(const db::StoreHealth& h) {
  return {{"ok", h.ok},
          {"disk_full", h.disk_full},
          {"error", h.ok ? json() : json(h.error)},
          {"failed_since", h.ok ? json() : json(iso8601(h.failed_since))},
          {"failures", h.failures},
          {"lost_samples", h.lost},
          {"recreated", h.recreated},
          {"incident", h.incident.empty() ? json() : json(h.incident)},
          {"incident_at", h.incident.empty() ? json() : json(iso8601(h.incident_at))}};
}

}  // namespace testbed::server
