// Tests robot_client/lockfree.h: SpscQueue (FIFO, full/empty, wraparound) and SeqlockBox
// (single-thread semantics, and a writer/reader stress that must never see a torn value).
#include "robot_client/lockfree.h"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <thread>

namespace testbed::robot {
namespace {

// ---- SpscQueue -----------------------------------------------------------------------

TEST(SpscQueue, EmptyQueuePopsNothing) {
  SpscQueue<int, 4> q;
  EXPECT_FALSE(q.pop().has_value());
  EXPECT_FALSE(q.pop().has_value());
}

TEST(SpscQueue, PopsInPushOrder) {
  SpscQueue<int, 8> q;
  for (int i = 1; i <= 5; ++i) ASSERT_TRUE(q.push(i * 10));
  for (int i = 1; i <= 5; ++i) {
    const auto v = q.pop();
    ASSERT_TRUE(v.has_value());
    EXPECT_EQ(*v, i * 10);
  }
  EXPECT_FALSE(q.pop().has_value());
}

TEST(SpscQueue, HoldsCapacityMinusOneThenRefuses) {
  SpscQueue<int, 4> q;  // capacity 3
  EXPECT_TRUE(q.push(1));
  EXPECT_TRUE(q.push(2));
  EXPECT_TRUE(q.push(3));
  EXPECT_FALSE(q.push(4));
  EXPECT_FALSE(q.push(5));
  // A refused push leaves the contents alone; one pop makes room for one push.
  EXPECT_EQ(q.pop(), 1);
  EXPECT_TRUE(q.push(6));
  EXPECT_FALSE(q.push(7));
  EXPECT_EQ(q.pop(), 2);
  EXPECT_EQ(q.pop(), 3);
  EXPECT_EQ(q.pop(), 6);
  EXPECT_FALSE(q.pop().has_value());
}

TEST(SpscQueue, WrapsAroundTheRingKeepingOrder) {
  SpscQueue<std::uint32_t, 5> q;  // capacity 4; indices wrap every 5 pushes
  std::uint32_t next_in = 0, next_out = 0;
  // Uneven batches so that head and tail cross the end of the array at every offset.
  for (int round = 0; round < 200; ++round) {
    const int in = 1 + round % 4, out = 1 + (round * 7) % 4;
    for (int i = 0; i < in; ++i)
      if (q.push(next_in)) ++next_in;
    for (int i = 0; i < out; ++i) {
      const auto v = q.pop();
      if (!v) break;
      EXPECT_EQ(*v, next_out);
      ++next_out;
    }
  }
  while (const auto v = q.pop()) EXPECT_EQ(*v, next_out++);
  EXPECT_EQ(next_out, next_in);
  EXPECT_GT(next_in, 100u);
}

struct Item {
  std::uint32_t a = 0;
  double b = 0;
};

TEST(SpscQueue, CarriesTriviallyCopyableStructs) {
  SpscQueue<Item, 3> q;
  ASSERT_TRUE(q.push({7, 2.5}));
  ASSERT_TRUE(q.push({8, -1.0}));
  EXPECT_FALSE(q.push({9, 0}));
  const auto x = q.pop();
  ASSERT_TRUE(x);
  EXPECT_EQ(x->a, 7u);
  EXPECT_EQ(x->b, 2.5);
}

// ---- SeqlockBox ----------------------------------------------------------------------

// Every field equal to the counter it was stored with; the size is not a multiple of
// the box's word so that the last word is partly padding.
struct Wide {
  std::uint64_t f[9];
  std::uint32_t tail;
};

Wide wide(std::uint64_t n) {
  Wide w{};
  for (auto& x : w.f) x = n;
  w.tail = static_cast<std::uint32_t>(n);
  return w;
}

bool consistent(const Wide& w) {
  for (const auto x : w.f)
    if (x != w.f[0]) return false;
  return w.tail == static_cast<std::uint32_t>(w.f[0]);
}

TEST(SeqlockBox, NeverWrittenIsVersionZeroAndZeroValue) {
  SeqlockBox<Wide> box;
  unsigned version = 99;
  const Wide w = box.load(&version);
  EXPECT_EQ(version, 0u);
  EXPECT_TRUE(consistent(w));
  EXPECT_EQ(w.f[0], 0u);
}

TEST(SeqlockBox, LoadReturnsTheNewestStoreAndCountsVersions) {
  SeqlockBox<Wide> box;
  unsigned version = 0;
  box.store(wide(5));
  EXPECT_EQ(box.load(&version).f[3], 5u);
  EXPECT_EQ(version, 1u);
  box.store(wide(6));
  box.store(wide(7));
  const Wide w = box.load(&version);
  EXPECT_TRUE(consistent(w));
  EXPECT_EQ(w.f[0], 7u);
  EXPECT_EQ(version, 3u);
  // Loading does not consume: the same value and version again, and without a version.
  EXPECT_EQ(box.load(&version).f[8], 7u);
  EXPECT_EQ(version, 3u);
  EXPECT_EQ(box.load().tail, 7u);
}

TEST(SeqlockBox, SmallAndOddSizedValuesRoundTrip) {
  struct Odd {
    std::uint8_t a, b, c;
  };
  SeqlockBox<Odd> box;
  box.store({1, 2, 3});
  const Odd o = box.load();
  EXPECT_EQ(o.a, 1);
  EXPECT_EQ(o.b, 2);
  EXPECT_EQ(o.c, 3);
  SeqlockBox<double> d;
  d.store(-0.125);
  EXPECT_EQ(d.load(), -0.125);
}

TEST(SeqlockBox, ConcurrentReaderNeverSeesATornValue) {
  constexpr std::uint64_t kWrites = 200'000;
  constexpr long kMaxReads = 20'000'000;  // bounds the reader if the writer finished early
  SeqlockBox<Wide> box;
  long torn = 0, version_mismatch = 0, backwards = 0, reads = 0;
  std::uint64_t last_seen = 0;

  std::thread writer([&] {
    for (std::uint64_t n = 1; n <= kWrites; ++n) box.store(wide(n));
  });
  std::thread reader([&] {
    unsigned last_version = 0;
    while (reads < kMaxReads && last_seen < kWrites) {
      unsigned version = 0;
      const Wide w = box.load(&version);
      ++reads;
      if (!consistent(w)) ++torn;
      // The n-th store is version n: a value and its version must agree.
      if (w.f[0] != version) ++version_mismatch;
      if (version < last_version) ++backwards;
      last_version = version;
      last_seen = w.f[0];
    }
  });
  writer.join();
  reader.join();

  EXPECT_EQ(torn, 0);
  EXPECT_EQ(version_mismatch, 0);
  EXPECT_EQ(backwards, 0);
  EXPECT_GT(reads, 0);
  // Once the writer is done, the reader catches the last value (unless the bound hit first).
  if (reads < kMaxReads) {
    EXPECT_EQ(last_seen, kWrites);
  }
  unsigned version = 0;
  EXPECT_EQ(box.load(&version).f[0], kWrites);
  EXPECT_EQ(version, kWrites);
}

TEST(SpscQueue, ConcurrentProducerAndConsumerKeepOrder) {
  constexpr std::uint32_t kItems = 100'000;
  // Bounds both loops (a full or empty queue yields the core to the other thread).
  constexpr long kMaxWaits = 10'000'000;
  SpscQueue<std::uint32_t, 64> q;
  long out_of_order = 0;
  std::uint32_t received = 0;
  std::thread producer([&] {
    long waits = 0;
    for (std::uint32_t n = 0; n < kItems && waits < kMaxWaits;) {
      if (q.push(n)) {
        ++n;
      } else {
        ++waits;
        std::this_thread::yield();
      }
    }
  });
  std::thread consumer([&] {
    long waits = 0;
    while (received < kItems && waits < kMaxWaits) {
      if (const auto v = q.pop()) {
        if (*v != received) ++out_of_order;
        ++received;
      } else {
        ++waits;
        std::this_thread::yield();
      }
    }
  });
  producer.join();
  consumer.join();
  EXPECT_EQ(out_of_order, 0);
  EXPECT_EQ(received, kItems);
}

}  // namespace
}  // namespace testbed::robot
