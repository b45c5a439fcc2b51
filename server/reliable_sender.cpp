#include "server/reliable_sender.h"

#include <type_traits>
#include <variant>

namespace testbed::server {

Outgoing ReliableSender::send(std::int64_t now_ns, std::uint32_t robot,
                              const boost::asio::ip::udp::endpoint& to,
                              const protocol::Message& msg, std::uint32_t seq, Done done) {
  Pending p;
  p.robot = robot;
  p.msg = msg;
  p.type = std::visit([](const auto& m) { return std::decay_t<decltype(m)>::kType; }, msg);
  std::erase_if(pending_, [&](const Pending& q) { return q.robot == robot && q.type == p.type; });
  p.first_seq = seq;
  p.next_ns = now_ns + kResendNs;
  p.tries = 1;
  p.done = std::move(done);
  pending_.push_back(std::move(p));
  return {to, msg, seq};
}

bool ReliableSender::on_ack(std::int64_t now_ns, std::uint32_t robot, const protocol::Ack& a) {
  for (auto it = pending_.begin(); it != pending_.end(); ++it) {
    if (it->robot != robot || it->type != a.acked_type || a.acked_seq < it->first_seq) continue;
    auto done = std::move(it->done);
    pending_.erase(it);
    if (done)
      done(now_ns, a.status == protocol::AckStatus::kOk ? Delivery::kAcked : Delivery::kRefused,
           a.status);
    return true;
  }
  return false;
}

ReliableSender::Due ReliableSender::poll(std::int64_t now_ns, const Locate& locate) {
  Due due;
  for (auto it = pending_.begin(); it != pending_.end();) {
    const boost::asio::ip::udp::endpoint* to = it->next_ns <= now_ns ? locate(it->robot) : nullptr;
    if (to) {
      if (it->tries >= kMaxTries) {
        if (it->done) due.gave_up.push_back(std::move(it->done));
        it = pending_.erase(it);
        continue;
      }
      due.resends.push_back({*to, it->msg});
      ++it->tries;
      it->next_ns = now_ns + kResendNs;
    }
    ++it;
  }
  return due;
}

void ReliableSender::forget(std::uint32_t robot) {
  std::erase_if(pending_, [&](const Pending& p) { return p.robot == robot; });
}

}  // namespace testbed::server
