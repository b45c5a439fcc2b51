// Commands resent until their ACK (docs/protocol.md, "Reliability"): ASSIGN, START, STOP,
// ESTOP. One outstanding command per robot and message type: a newer one replaces it
// (without telling the older one's caller). No clock, no socket, no numbering: the caller
// passes the time in and polls, and numbers and sends what these return.
#pragma once

#include <boost/asio/ip/udp.hpp>
#include <cstdint>
#include <functional>
#include <vector>

#include "protocol/messages.h"
#include "server/outputs.h"

namespace testbed::server {

enum class Delivery {
  kAcked,     // ACK with status ok
  kRefused,   // ACK with another status (the daemon said why)
  kNoAnswer,  // no ACK after kMaxTries sends, or no such robot
};

class ReliableSender {
 public:
  static constexpr std::int64_t kResendNs = 100'000'000;  // resend an un-ACKed command after 100 ms
  static constexpr int kMaxTries = 30;                    // sends before it gives up

  // Called once with the time of the ACK (or of the give-up), the outcome and the ACK's
  // status (kOk for kNoAnswer).
  using Done = std::function<void(std::int64_t now_ns, Delivery, protocol::AckStatus)>;
  // Where robot `id` is now, or nullptr when it is not known (its resends then wait).
  using Locate = std::function<const boost::asio::ip::udp::endpoint*(std::uint32_t id)>;

  // Keeps `msg`, sent now to `robot` at `to` numbered `seq`, until its ACK; returns that
  // datagram, for the caller to send.
  Outgoing send(std::int64_t now_ns, std::uint32_t robot, const boost::asio::ip::udp::endpoint& to,
                const protocol::Message& msg, std::uint32_t seq, Done done = {});
  // An ACK from `robot`: completes the command it acknowledges (its type, a seq at or past
  // the first send) and returns true; false for an ACK of nothing outstanding.
  bool on_ack(std::int64_t now_ns, std::uint32_t robot, const protocol::Ack& ack);
  // What poll() found due: the datagrams to send again (the caller numbers each anew), then
  // the commands past kMaxTries that gave up, to be told done(kNoAnswer) after the resends.
  struct Resend {
    boost::asio::ip::udp::endpoint to;
    protocol::Message msg;
  };
  struct Due {
    std::vector<Resend> resends;
    std::vector<Done> gave_up;  // empty callbacks left out
  };
  // What is due at now_ns, to where `locate` says; counts those resends as sent.
  Due poll(std::int64_t now_ns, const Locate& locate);
  // Forgets robot's commands without telling their callers (a daemon that restarted).
  void forget(std::uint32_t robot);
  bool empty() const { return pending_.empty(); }
  std::size_t size() const { return pending_.size(); }

 private:
  struct Pending {
    std::uint32_t robot = 0;
    protocol::MsgType type{};
    protocol::Message msg;
    std::uint32_t first_seq = 0;
    std::int64_t next_ns = 0;
    int tries = 0;
    Done done;
  };
  std::vector<Pending> pending_;
};

}  // namespace testbed::server
