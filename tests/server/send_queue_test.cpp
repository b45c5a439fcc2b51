// Tests server/send_queue.h: a client's bounded queue keeps the order, drops the oldest
// waiting snapshot when full, never an event, and refuses everything past the hard cap.
#include "server/send_queue.h"

#include <gtest/gtest.h>

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace testbed::server {
namespace {

using Push = SendQueue::Push;

SharedMessage msg(const std::string& text) { return std::make_shared<const std::string>(text); }

std::vector<std::string> drain(SendQueue& q) {
  std::vector<std::string> out;
  while (!q.empty()) out.push_back(*q.pop());
  return out;
}

TEST(SendQueue, KeepsTheOrderOfMixedMessages) {
  SendQueue q;
  EXPECT_TRUE(q.empty());
  EXPECT_EQ(q.push(msg("s1"), false), Push::kQueued);
  EXPECT_EQ(q.push(msg("e1"), true), Push::kQueued);
  EXPECT_EQ(q.push(msg("s2"), false), Push::kQueued);
  EXPECT_EQ(q.size(), 3u);
  EXPECT_EQ(q.snapshots(), 2u);
  EXPECT_EQ(drain(q), (std::vector<std::string>{"s1", "e1", "s2"}));
  EXPECT_EQ(q.snapshots(), 0u);
  EXPECT_EQ(q.dropped(), 0u);
}

TEST(SendQueue, FullOfSnapshotsDropsTheOldestOneAndCountsIt) {
  SendQueue q({3, 100});
  for (const char* s : {"s1", "s2", "s3"}) EXPECT_EQ(q.push(msg(s), false), Push::kQueued);
  EXPECT_EQ(q.push(msg("s4"), false), Push::kDroppedOldest);
  EXPECT_EQ(q.push(msg("s5"), false), Push::kDroppedOldest);
  EXPECT_EQ(q.dropped(), 2u);
  EXPECT_EQ(q.snapshots(), 3u);
  EXPECT_EQ(drain(q), (std::vector<std::string>{"s3", "s4", "s5"}));
}

TEST(SendQueue, EventsAreNeverDroppedAndKeepTheirPlace) {
  SendQueue q({2, 100});
  q.push(msg("s1"), false);
  q.push(msg("e1"), true);
  q.push(msg("s2"), false);
  q.push(msg("e2"), true);
  EXPECT_EQ(q.push(msg("s3"), false), Push::kDroppedOldest);  // s1 goes, e1 stays first
  EXPECT_EQ(q.push(msg("s4"), false), Push::kDroppedOldest);  // then s2
  for (int i = 0; i < 20; ++i) EXPECT_EQ(q.push(msg("e"), true), Push::kQueued);
  EXPECT_EQ(q.dropped(), 2u);
  const std::vector<std::string> got = drain(q);
  ASSERT_EQ(got.size(), 24u);
  EXPECT_EQ(std::vector<std::string>(got.begin(), got.begin() + 4),
            (std::vector<std::string>{"e1", "e2", "s3", "s4"}));
}

TEST(SendQueue, HardCapRefusesFurtherMessagesAsOverflow) {
  SendQueue q({2, 5});
  for (int i = 0; i < 5; ++i) EXPECT_EQ(q.push(msg("e"), true), Push::kQueued);
  EXPECT_EQ(q.push(msg("e6"), true), Push::kOverflow);
  EXPECT_EQ(q.push(msg("s1"), false), Push::kOverflow);  // no snapshot to drop for it
  EXPECT_EQ(q.size(), 5u);
  EXPECT_EQ(q.overflows(), 2u);
  EXPECT_EQ(q.dropped(), 0u);
}

TEST(SendQueue, AtTheCapANewSnapshotStillReplacesTheOldestOne) {
  SendQueue q({2, 4});
  q.push(msg("s1"), false);
  q.push(msg("e1"), true);
  q.push(msg("e2"), true);
  q.push(msg("s2"), false);
  EXPECT_EQ(q.push(msg("s3"), false), Push::kDroppedOldest);
  EXPECT_EQ(q.push(msg("e3"), true), Push::kOverflow);
  EXPECT_EQ(drain(q), (std::vector<std::string>{"e1", "e2", "s2", "s3"}));
}

TEST(SendQueue, PoppedMessageIsTheSharedObject) {
  SendQueue a, b;
  const SharedMessage m = msg("once");
  a.push(m, false);
  b.push(m, false);
  EXPECT_EQ(a.pop().get(), m.get());
  EXPECT_EQ(b.pop().get(), m.get());
}

TEST(SendQueue, ClearForgetsEverythingButTheCounts) {
  SendQueue q({1, 10});
  q.push(msg("s1"), false);
  q.push(msg("s2"), false);
  q.push(msg("e1"), true);
  q.clear();
  EXPECT_TRUE(q.empty());
  EXPECT_EQ(q.snapshots(), 0u);
  EXPECT_EQ(q.dropped(), 1u);
  EXPECT_EQ(q.push(msg("s3"), false), Push::kQueued);
}

TEST(SendQueue, BadLimitsThrow) {
  EXPECT_THROW(SendQueue({0, 10}), std::invalid_argument);
  EXPECT_THROW(SendQueue({8, 4}), std::invalid_argument);
}

TEST(SendQueueDeathTest, NullMessagesAndEmptyPopsAreInvariantViolations) {
  SendQueue q;
  EXPECT_DEATH(q.push(nullptr, true), "null message");
  EXPECT_DEATH(q.pop(), "empty");
}

}  // namespace
}  // namespace testbed::server
