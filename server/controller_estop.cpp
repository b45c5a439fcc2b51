// E-STOP: POST /api/estop, SIGUSR1 and the UDP path of testbed-estop (docs/protocol.md,
// "E-STOP without HTTP") all end here. One round at a time: every daemon is sent ESTOP,
// resent until it ACKs (ReliableSender); the round ends when all have answered or their
// resends gave up, or at kEstopRoundNs, whichever comes first. An ESTOP from an operator's
// tool (sender protocol::kOperatorId, any endpoint; signed when the lab has a key) E-STOPs
// every daemon as estop() does, and is answered with ESTOP_REPORTs.
#include "server/experiment_controller.h"

namespace testbed::server {

using boost::asio::ip::udp;

namespace {
// Longer than the ReliableSender's resends (30 × 100 ms): the round always ends.
constexpr std::int64_t kEstopRoundNs = 3'500'000'000;
// A finished UDP request is remembered this long, so that a resent request (its report
// lost) is answered again rather than starting another round.
constexpr std::int64_t kRequestMemoryNs = 5'000'000'000;
constexpr std::size_t kRequestsMax = 64;
}  // namespace

struct ExperimentController::EstopRound {
  int robots = 0, acked = 0, outstanding = 0;
  bool finished = false;
  std::int64_t deadline_ns = 0;
  std::vector<std::function<void(std::int64_t, int, int)>> waiters;  // (now, robots, acked)
};

struct ExperimentController::EstopRequest {
  udp::endpoint from;
  protocol::EstopReport report;
  std::int64_t finished_ns = 0;  // 0 while its round runs
};

Commanded ExperimentController::estop(std::int64_t now, const std::string& source) {
  const int n = estop_all(now, source, {});
  return {{CommandStatus::kOk, {{"estop", true}, {"robots", n}}}, take()};
}

int ExperimentController::estop_all(std::int64_t now, const std::string& source,
                                    std::function<void(std::int64_t, int, int)> done) {
  if (const auto round = estop_round_; round && !round->finished) {  // join: already resent
    if (done) round->waiters.push_back(std::move(done));
    return round->robots;
  }
  auto round = std::make_shared<EstopRound>();
  estop_round_ = round;
  round->deadline_ns = now + kEstopRoundNs;
  if (done) round->waiters.push_back(std::move(done));
  const auto links = registry_.all();
  round->robots = round->outstanding = static_cast<int>(links.size());
  for (RobotLink* l : links)
    send_reliable(now, l->id, protocol::Estop{},
                  [this, round](std::int64_t t, Delivery d, protocol::AckStatus) {
                    if (round->finished) return;
                    if (d == Delivery::kAcked) ++round->acked;
                    if (--round->outstanding == 0) finish_estop(t, round);
                  });
  const nlohmann::json detail = {{"robots", round->robots}, {"source", source}};
  if (Experiment* e = active()) {
    event(now, e, "", "estop", detail);
    end(now, *e, ExperimentStatus::kStopped, "estop");
  }
  event(now, nullptr, "", "estop", detail);
  if (round->outstanding == 0 && !round->finished) finish_estop(now, round);
  return round->robots;
}

void ExperimentController::finish_overdue_estop(std::int64_t now) {
  if (const auto round = estop_round_; round && !round->finished && now >= round->deadline_ns)
    finish_estop(now, round);
}

void ExperimentController::finish_estop(std::int64_t now,
                                        const std::shared_ptr<EstopRound>& round) {
  if (round->finished) return;
  round->finished = true;
  if (estop_round_ == round) estop_round_.reset();
  if (round->acked < round->robots)
    event(now, nullptr, "", "estop_unacknowledged",
          {{"robots", round->robots}, {"acked", round->acked}});
  for (auto& w : std::exchange(round->waiters, {})) w(now, round->robots, round->acked);
}

void ExperimentController::on_estop_request(std::int64_t now, const udp::endpoint& from,
                                            std::uint32_t seq) {
  std::erase_if(estop_requests_, [&](const auto& r) {
    return r->finished_ns != 0 && now - r->finished_ns > kRequestMemoryNs;
  });
  for (const auto& r : estop_requests_)
    if (r->from == from) return send(from, r->report), void();  // a resend: answer again
  if (estop_requests_.size() >= kRequestsMax) estop_requests_.erase(estop_requests_.begin());
  auto request = std::make_shared<EstopRequest>();
  request->from = from;
  request->report.acked_seq = seq;
  estop_requests_.push_back(request);
  const std::string source =
      "udp " + from.address().to_string() + ":" + std::to_string(from.port());
  const auto weak = std::weak_ptr<EstopRequest>(request);
  const int n = estop_all(now, source, [this, weak](std::int64_t t, int robots, int acked) {
    const auto r = weak.lock();
    if (!r) return;
    r->report.robots = static_cast<std::uint32_t>(robots);
    r->report.acked = static_cast<std::uint32_t>(acked);
    r->report.done = 1;
    r->finished_ns = t;
    send(r->from, r->report);
  });
  if (request->report.done == 0) {  // received; under way (a round of no robots is done at once)
    request->report.robots = static_cast<std::uint32_t>(n);
    send(from, request->report);
  }
}

}  // namespace testbed::server
