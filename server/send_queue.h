// One WebSocket client's outgoing messages (cf. Beast chat-multi's per-session queue and
// advanced_server's queue limit): messages serialized once for every client, shared as
// shared_ptr<const std::string>. Snapshots are periodic and a newer one supersedes an older
// one, so when the client is slow the OLDEST waiting snapshot is dropped; events (and
// control messages such as hello) are never dropped. A client so slow that even the events
// pile up past a hard cap is to be disconnected. No IO, no clock, no threads: the owner
// (one session, on the io thread) pops the front before writing it, so the message being
// written is never in here.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>

#include "common/check.h"

namespace testbed::server {

using SharedMessage = std::shared_ptr<const std::string>;

struct SendQueueLimits {
  std::size_t max_snapshots = 8;     // waiting snapshots; >= 1
  std::size_t max_messages = 10000;  // waiting messages of either kind; >= max_snapshots

  void validate() const {
    if (max_snapshots < 1 || max_messages < max_snapshots)
      throw std::invalid_argument("SendQueueLimits: need 1 <= max_snapshots <= max_messages (got " +
                                  std::to_string(max_snapshots) + ", " +
                                  std::to_string(max_messages) + ")");
  }
};

class SendQueue {
 public:
  enum class Push {
    kQueued,         // added at the back
    kDroppedOldest,  // added at the back, after dropping the oldest waiting snapshot
    kOverflow,       // not added: max_messages are waiting; the client is too slow
  };

  explicit SendQueue(SendQueueLimits limits = {}) : limits_(limits) { limits_.validate(); }

  // `is_event`: never dropped (events, hello); otherwise a snapshot. Precondition: non-null.
  Push push(SharedMessage message, bool is_event) {
    TESTBED_CHECK(message != nullptr, "SendQueue::push: null message");
    Push result = Push::kQueued;
    if (!is_event && snapshots_ >= limits_.max_snapshots) {
      drop_oldest_snapshot();
      result = Push::kDroppedOldest;
    } else if (items_.size() >= limits_.max_messages) {
      ++overflows_;
      return Push::kOverflow;
    }
    items_.push_back({std::move(message), is_event});
    if (!is_event) ++snapshots_;
    return result;
  }

  bool empty() const { return items_.empty(); }
  std::size_t size() const { return items_.size(); }
  std::size_t snapshots() const { return snapshots_; }  // waiting snapshots

  // The oldest waiting message and its kind; precondition: !empty().
  SharedMessage pop() {
    TESTBED_CHECK(!items_.empty(), "SendQueue::pop: empty");
    Item front = std::move(items_.front());
    items_.pop_front();
    if (!front.is_event) --snapshots_;
    return std::move(front.message);
  }

  void clear() {
    items_.clear();
    snapshots_ = 0;
  }

  std::uint64_t dropped() const { return dropped_; }      // snapshots dropped so far
  std::uint64_t overflows() const { return overflows_; }  // pushes refused (kOverflow)
  const SendQueueLimits& limits() const { return limits_; }

 private:
  struct Item {
    SharedMessage message;
    bool is_event = false;
  };

  void drop_oldest_snapshot() {
    for (auto it = items_.begin(); it != items_.end(); ++it) {
      if (it->is_event) continue;
      items_.erase(it);
      --snapshots_;
      ++dropped_;
      return;
    }
  }

  SendQueueLimits limits_;
  std::deque<Item> items_;
  std::size_t snapshots_ = 0;
  std::uint64_t dropped_ = 0, overflows_ = 0;
};

}  // namespace testbed::server
