// Tests server/reliable_sender.*: resends every kResendNs until the ACK, the ACK that
// completes (type, seq), a newer command replacing an older one, refusals, the give-up
// after kMaxTries, and forgetting a robot. On a fake clock; the test numbers and keeps what
// the sender returns to (re)send, as the core does.
#include "server/reliable_sender.h"

#include <gtest/gtest.h>

#include <optional>

#include "tests/server/controller_fixture.h"

namespace testbed::server::test {
namespace {

class Sender : public ::testing::Test {
 protected:
  const udp::endpoint* locate(std::uint32_t id) const { return id == 7 ? &robot_ : nullptr; }
  // Sends as the core does: numbered by the caller (1, 2, ...).
  void send(std::int64_t at, std::uint32_t robot, const protocol::Message& msg,
            ReliableSender::Done done = {}) {
    sent_.push_back(sender_.send(at, robot, robot_, msg, ++seq_, std::move(done)));
  }
  // Resends what is due (each numbered anew), then tells the give-ups.
  void poll(std::int64_t at) {
    ReliableSender::Due due = sender_.poll(at, [this](std::uint32_t id) { return locate(id); });
    for (const ReliableSender::Resend& r : due.resends) sent_.push_back({r.to, r.msg, ++seq_});
    for (ReliableSender::Done& d : due.gave_up)
      d(at, Delivery::kNoAnswer, protocol::AckStatus::kOk);
  }
  ReliableSender::Done record() {
    return [this](std::int64_t t, Delivery d, protocol::AckStatus s) { outcome_ = {t, d, s}; };
  }
  struct Outcome {
    std::int64_t t;
    Delivery delivery;
    protocol::AckStatus status;
  };
  udp::endpoint robot_{boost::asio::ip::make_address("127.0.0.1"), 40007};
  std::vector<Outgoing> sent_;
  std::uint32_t seq_ = 0;
  ReliableSender sender_;
  std::optional<Outcome> outcome_;
};

TEST_F(Sender, ResendsEveryPeriodUntilTheAck) {
  send(0, 7, protocol::Stop{3}, record());
  poll(ReliableSender::kResendNs - 1);
  EXPECT_EQ(sent_.size(), 1u);
  poll(ReliableSender::kResendNs);
  poll(ReliableSender::kResendNs + 50 * kMs);  // not due again yet
  EXPECT_EQ(sent_.size(), 2u);
  poll(2 * ReliableSender::kResendNs);
  EXPECT_EQ(sent_.size(), 3u);
  // An ACK of another type, or from another robot, completes nothing.
  EXPECT_FALSE(
      sender_.on_ack(250 * kMs, 7, {protocol::MsgType::kStart, 3, protocol::AckStatus::kOk}));
  EXPECT_FALSE(
      sender_.on_ack(250 * kMs, 8, {protocol::MsgType::kStop, 3, protocol::AckStatus::kOk}));
  EXPECT_FALSE(outcome_);
  // The ACK of any of its sends completes it (here the second's seq).
  EXPECT_TRUE(
      sender_.on_ack(250 * kMs, 7, {protocol::MsgType::kStop, 2, protocol::AckStatus::kOk}));
  ASSERT_TRUE(outcome_);
  EXPECT_EQ(outcome_->t, 250 * kMs);
  EXPECT_EQ(outcome_->delivery, Delivery::kAcked);
  EXPECT_TRUE(sender_.empty());
  poll(kS);
  EXPECT_EQ(sent_.size(), 3u);
}

TEST_F(Sender, AnAckOfAnEarlierCommandDoesNotCompleteANewerOne) {
  send(0, 7, protocol::Stop{3});                   // seq 1
  send(10 * kMs, 7, protocol::Stop{4}, record());  // seq 2 replaces it
  EXPECT_EQ(sender_.size(), 1u);
  EXPECT_FALSE(
      sender_.on_ack(20 * kMs, 7, {protocol::MsgType::kStop, 1, protocol::AckStatus::kOk}));
  EXPECT_FALSE(outcome_);
  EXPECT_TRUE(sender_.on_ack(20 * kMs, 7, {protocol::MsgType::kStop, 2, protocol::AckStatus::kOk}));
  ASSERT_TRUE(outcome_);
}

TEST_F(Sender, ARefusalCarriesItsStatus) {
  send(0, 7, protocol::Stop{3}, record());
  sender_.on_ack(kMs, 7, {protocol::MsgType::kStop, 1, protocol::AckStatus::kBadLaw});
  ASSERT_TRUE(outcome_);
  EXPECT_EQ(outcome_->delivery, Delivery::kRefused);
  EXPECT_EQ(outcome_->status, protocol::AckStatus::kBadLaw);
}

TEST_F(Sender, GivesUpAfterMaxTries) {
  send(0, 7, protocol::Stop{3}, record());
  std::int64_t t = 0;
  for (int i = 1; i < ReliableSender::kMaxTries; ++i) poll(t += ReliableSender::kResendNs);
  EXPECT_EQ(sent_.size(), static_cast<std::size_t>(ReliableSender::kMaxTries));
  EXPECT_FALSE(outcome_);
  poll(t += ReliableSender::kResendNs);
  EXPECT_EQ(sent_.size(), static_cast<std::size_t>(ReliableSender::kMaxTries));
  ASSERT_TRUE(outcome_);
  EXPECT_EQ(outcome_->delivery, Delivery::kNoAnswer);
  EXPECT_EQ(outcome_->t, t);
  EXPECT_TRUE(sender_.empty());
}

TEST_F(Sender, ARobotNowhereWaitsAndAForgottenOneIsNeverTold) {
  send(0, 8, protocol::Stop{3}, record());  // 8: locate finds it nowhere
  poll(kS);
  EXPECT_EQ(sent_.size(), 1u);
  EXPECT_FALSE(sender_.empty());
  sender_.forget(8);
  EXPECT_TRUE(sender_.empty());
  EXPECT_FALSE(outcome_);
}

}  // namespace
}  // namespace testbed::server::test
