// Which server datagrams a daemon takes: never one older than what it already has.
// Stale (reordered, delayed) and duplicated datagrams are recognised and counted, never
// used. Network thread only.
#pragma once

#include <cstdint>

#include "robot_client/input.h"

namespace testbed::robot {

enum class Freshness : std::uint8_t { kFresh, kDuplicate, kStale };

// REFERENCE and LEADER_STATE, each a stream of its own (a follower that switches between
// its leader and the reference, docs/scenarios.md "leader_loss", may get both for a
// moment). Two checks, each covering the other's blind spot:
// - the server's header seq, per stream: a datagram with a seq not greater than that of
//   the newest one taken is a duplicate (equal) or stale (smaller). Forgotten after a
//   WELCOME, since a restarted server numbers from 1 again.
// - the sample's own time t, per experiment and stream (and leader robot): a sample not
//   newer than the newest one taken is stale, whatever its seq. This holds across a
//   WELCOME, and catches a relayed leader state older than one already relayed (each relay
//   is a new datagram with a new seq) and the states of a leader daemon restarted before
//   it is started again.
class InputFilter {
 public:
  Freshness take(const InputSample& in);
  void forget_sequence();  // after a WELCOME

 private:
  struct Stream {
    bool any = false;
    std::uint32_t seq = 0;         // header seq of the newest one taken
    bool seq_known = false;        // false after forget_sequence()
    std::uint32_t experiment = 0;  // and its experiment,
    std::uint32_t leader_id = 0;   // leader robot (LEADER_STATE),
    double t = 0;                  // and time [s]
  };
  static Freshness take(Stream& s, const InputSample& in, std::uint32_t leader_id);
  Stream reference_, leader_;
};

// ASSIGN, START, STOP and ESTOP: a copy older than the newest command taken is stale — a
// START resent before a STOP and delivered after it must not restart the robot; the same
// seq twice is a duplicate. Resent copies carry new seqs, so they pass. Forgotten after a
// WELCOME.
class CommandFilter {
 public:
  Freshness take(std::uint32_t seq);
  void forget_sequence() { any_ = false; }

 private:
  bool any_ = false;
  std::uint32_t seq_ = 0;
};

}  // namespace testbed::robot
