// E-STOP: POST /api/estop, SIGUSR1 and the UDP path of testbed-estop (docs/protocol.md,
// "E-STOP without HTTP") all end here. One round at a time: every daemon is sent ESTOP,
// resent until it ACKs (send_reliable); the round ends when all have answered or their
// resends gave up, or at kRoundMax, whichever comes first.
#include <boost/asio/steady_timer.hpp>
#include <chrono>

#include "protocol/clock.h"
#include "server/hub.h"

namespace testbed::server {

namespace asio = boost::asio;
using asio::ip::udp;

namespace {
// Longer than send_reliable's resends (30 × 100 ms): the round always ends.
constexpr auto kRoundMax = std::chrono::milliseconds(3500);
// A finished UDP request is remembered this long, so that a resent request (its report
// lost) is answered again rather than starting another round.
constexpr std::int64_t kRequestMemoryNs = 5'000'000'000;
constexpr std::size_t kRequestsMax = 64;
}  // namespace

struct Hub::EstopRound {
  explicit EstopRound(asio::io_context& io) : deadline(io) {}
  int robots = 0, acked = 0, outstanding = 0;
  bool finished = false;
  std::vector<std::function<void(int, int)>> waiters;
  asio::steady_timer deadline;
};

struct Hub::EstopRequest {
  udp::endpoint from;
  protocol::EstopReport report;
  std::int64_t finished_ns = 0;  // 0 while its round runs
};

ApiReply Hub::estop(const std::string& source) {
  const int n = estop_all(source, {});
  return {200, {{"estop", true}, {"robots", n}}};
}

int Hub::estop_all(const std::string& source, std::function<void(int, int)> done) {
  if (const auto round = estop_round_; round && !round->finished) {  // join: already resent
    if (done) round->waiters.push_back(std::move(done));
    return round->robots;
  }
  auto round = std::make_shared<EstopRound>(io_);
  estop_round_ = round;
  if (done) round->waiters.push_back(std::move(done));
  const auto links = registry_.all();
  round->robots = round->outstanding = static_cast<int>(links.size());
  for (RobotLink* l : links)
    send_reliable(l->id, protocol::Estop{}, [this, round](Outcome o) {
      if (round->finished) return;
      if (o == Outcome::kOk) ++round->acked;
      if (--round->outstanding == 0) finish_estop(round);
    });
  const nlohmann::json detail = {{"robots", round->robots}, {"source", source}};
  if (Experiment* e = active()) {
    event(e, "", "estop", detail);
    end(*e, ExperimentStatus::kStopped, "estop");
  }
  event(nullptr, "", "estop", detail);
  if (round->outstanding == 0 && !round->finished) {
    finish_estop(round);
  } else if (!round->finished) {
    round->deadline.expires_after(kRoundMax);
    round->deadline.async_wait([this, round](const boost::system::error_code& ec) {
      if (!ec) finish_estop(round);
    });
  }
  return round->robots;
}

void Hub::finish_estop(const std::shared_ptr<EstopRound>& round) {
  if (round->finished) return;
  round->finished = true;
  round->deadline.cancel();
  if (estop_round_ == round) estop_round_.reset();
  if (round->acked < round->robots)
    event(nullptr, "", "estop_unacknowledged",
          {{"robots", round->robots}, {"acked", round->acked}});
  for (auto& w : std::exchange(round->waiters, {})) w(round->robots, round->acked);
}

void Hub::on_estop_request(const udp::endpoint& from, std::uint32_t seq) {
  const std::int64_t now = protocol::monotonic_ns();
  std::erase_if(estop_requests_, [&](const auto& r) {
    return r->finished_ns != 0 && now - r->finished_ns > kRequestMemoryNs;
  });
  for (const auto& r : estop_requests_)
    if (r->from == from) return udp_.send(from, r->report), void();  // a resend: answer again
  if (estop_requests_.size() >= kRequestsMax) estop_requests_.erase(estop_requests_.begin());
  auto request = std::make_shared<EstopRequest>();
  request->from = from;
  request->report.acked_seq = seq;
  estop_requests_.push_back(request);
  const std::string source =
      "udp " + from.address().to_string() + ":" + std::to_string(from.port());
  const auto weak = std::weak_ptr<EstopRequest>(request);
  const int n = estop_all(source, [this, weak](int robots, int acked) {
    const auto r = weak.lock();
    if (!r) return;
    r->report.robots = static_cast<std::uint32_t>(robots);
    r->report.acked = static_cast<std::uint32_t>(acked);
    r->report.done = 1;
    r->finished_ns = protocol::monotonic_ns();
    udp_.send(r->from, r->report);
  });
  if (request->report.done == 0) {  // received; under way (a round of no robots is done at once)
    request->report.robots = static_cast<std::uint32_t>(n);
    udp_.send(from, request->report);
  }
}

}  // namespace testbed::server
