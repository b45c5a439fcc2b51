// Lock-free hand-over between the network thread and the control thread
// (the control path never takes a lock; cf. realtime_tools' RealtimeBox).
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstring>
#include <optional>
#include <type_traits>

namespace testbed::robot {

// One writer, one reader, newest value wins. The writer never waits; the reader retries
// while a write is in progress (a seqlock). T must be trivially copyable.
template <class T>
class SeqlockBox {
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  void store(const T& v) {
    const unsigned s = seq_.load(std::memory_order_relaxed);
    seq_.store(s + 1, std::memory_order_relaxed);  // odd: writing
    std::atomic_thread_fence(std::memory_order_release);
    copy_in(v);
    seq_.store(s + 2, std::memory_order_release);
  }
  // The newest value and its version (0: never written). Never blocks the writer.
  T load(unsigned* version = nullptr) const {
    for (;;) {
      const unsigned s1 = seq_.load(std::memory_order_acquire);
      if (s1 & 1u) continue;
      T out = copy_out();
      std::atomic_thread_fence(std::memory_order_acquire);
      if (seq_.load(std::memory_order_relaxed) == s1) {
        if (version) *version = s1 / 2;
        return out;
      }
    }
  }

 private:
  // Word-wise relaxed atomic copies keep the race well-defined (and quiet under TSan).
  static constexpr std::size_t kWords = (sizeof(T) + sizeof(unsigned long) - 1) / sizeof(unsigned long);
  void copy_in(const T& v) {
    std::array<unsigned long, kWords> tmp{};
    std::memcpy(tmp.data(), &v, sizeof(T));
    for (std::size_t i = 0; i < kWords; ++i) data_[i].store(tmp[i], std::memory_order_relaxed);
  }
  T copy_out() const {
    std::array<unsigned long, kWords> tmp{};
    for (std::size_t i = 0; i < kWords; ++i) tmp[i] = data_[i].load(std::memory_order_relaxed);
    T out;
    std::memcpy(static_cast<void*>(&out), tmp.data(), sizeof(T));
    return out;
  }
  std::atomic<unsigned> seq_{0};
  std::array<std::atomic<unsigned long>, kWords> data_{};
};

// Single-producer single-consumer ring of capacity N-1. push() fails when full.
template <class T, std::size_t N>
class SpscQueue {
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  bool push(const T& v) {
    const std::size_t h = head_.load(std::memory_order_relaxed);
    const std::size_t next = (h + 1) % N;
    if (next == tail_.load(std::memory_order_acquire)) return false;
    items_[h] = v;
    head_.store(next, std::memory_order_release);
    return true;
  }
  std::optional<T> pop() {
    const std::size_t t = tail_.load(std::memory_order_relaxed);
    if (t == head_.load(std::memory_order_acquire)) return std::nullopt;
    T v = items_[t];
    tail_.store((t + 1) % N, std::memory_order_release);
    return v;
  }

 private:
  std::array<T, N> items_{};
  std::atomic<std::size_t> head_{0}, tail_{0};
};

}  // namespace testbed::robot
