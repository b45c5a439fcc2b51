// One robot daemon: the network side on the shared io_context (HELLO, PING, commands,
// REFERENCE / LEADER_STATE in) and the control loop on its own thread, scheduled on
// absolute deadlines. The two meet only in lock-free boxes; the control thread's one
// system call besides sleeping is a non-blocking sendto of its STATE reports.
#pragma once

#include <sys/socket.h>

#include <array>
#include <atomic>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "protocol/auth.h"
#include "protocol/messages.h"
#include "protocol/sealed_channel.h"
#include "robot_client/clock_sync.h"
#include "robot_client/drive.h"
#include "robot_client/hello_schedule.h"
#include "robot_client/input.h"
#include "robot_client/input_filter.h"
#include "robot_client/lockfree.h"
#include "robot_client/robot_agent.h"
#include "robot_client/sim_drive.h"

namespace testbed::robot {

struct DaemonConfig {
  std::string name;                              // the agent id it plays
  boost::asio::ip::udp::endpoint server;         // the command server
  std::uint16_t port = 0;                        // the UDP port to bind; 0: a free one
  protocol::PlantKind plant = protocol::PlantKind::kSim;
  AgentDefaults defaults;
  bool verbose = true;                           // one line per lifecycle event on stderr
  // The lab key (--key): every datagram sent is signed, every one received verified; a
  // datagram that fails is dropped and counted (DaemonCounters::auth) before anything
  // else looks at it. None: sends unsigned and drops signed datagrams.
  std::optional<protocol::AuthKey> key;
  protocol::ReplayConfig replay = {};
  std::function<std::int64_t()> wall_clock = protocol::wall_ns;  // [ns since 1970]
};

// The drive's fault state, handed from the control thread to the log.
struct DriveNote {
  bool fault = false;
  bool law = false;                       // the law's fault, not the drive's
  DriveStatus status = DriveStatus::kOk;  // the drive's
  std::uint32_t faults = 0;            // fault onsets so far
  std::array<char, 120> reason{};      // NUL-terminated, cut to fit
};

// Counters, readable from any thread.
struct DaemonCounters {
  // stale: older than one taken; duplicates: the same one again (input_filter.h).
  std::atomic<std::uint64_t> datagrams_in{0}, rejected{0}, stale{0}, duplicates{0};
  std::atomic<std::uint64_t> reports_dropped{0};
  std::atomic<std::uint64_t> operator_estops{0};  // ESTOPs taken from an operator's tool
};

// An ESTOP from an operator's tool (sender protocol::kOperatorId), handed to the control
// thread, which applies it and ACKs it to `addr`.
struct OperatorEstop {
  std::uint32_t seq = 0;  // header seq, for the ACK
  socklen_t addr_len = 0;
  sockaddr_storage addr{};
};

class RobotDaemon {
 public:
  // A real robot's drive; or a simulated plant, which is both its Drive and its Simulation.
  RobotDaemon(boost::asio::io_context& io, DaemonConfig config, std::unique_ptr<Drive> drive,
              Simulation* simulation = nullptr);
  RobotDaemon(boost::asio::io_context& io, DaemonConfig config, std::unique_ptr<SimDrive> drive);
  ~RobotDaemon();
  void start();  // begins HELLO and the control loop
  void stop();   // zero torque, joins the control thread, closes the socket

  const DaemonCounters& counters() const { return counters_; }
  // Received datagrams by authentication result (counted before the address check).
  protocol::AuthCounts auth_counts() const { return channel_.counts(); }
  bool welcomed() const { return robot_id_.load() != 0; }
  std::uint16_t port() const { return port_; }  // the UDP port bound (ESTOP reaches it here)

 private:
  void send_hello();
  void send_ping();
  void arm_timer();
  void receive();
  void on_datagram(std::size_t n);
  // An ESTOP from an operator's tool, from any endpoint: the one datagram a daemon takes
  // from anyone but its server (authenticated like every other one when it has a key).
  void on_operator(const protocol::Decoded& d);
  // Verifies the datagram of n bytes in rx_ (protocol::SealedChannel::open), logging a key
  // mismatch once; payload: its header and body.
  bool authentic(std::size_t n, std::size_t& payload);
  std::string auth_text() const;  // the auth counters, for the log
  template <class M>
  void send(const M& msg);
  void control_loop();
  // Waits, until deadline_ns at most, for the leader's STATE of the agent's current tick
  // (robot_client/input.h, awaits_leader_tick); the newest leader data then.
  InputSample await_leader(const RobotAgent& agent, std::int64_t deadline_ns);
  void publish_drive(const RobotAgent& agent, DriveNote& last);  // on a change of fault or reason
  void log(const std::string& line) const;

  boost::asio::io_context& io_;
  DaemonConfig cfg_;
  std::unique_ptr<Drive> drive_;
  Simulation* simulation_;  // the drive's, or none (a real robot)
  // seal() from both threads under send_mutex_, open() on the network thread only.
  protocol::SealedChannel channel_;
  boost::asio::ip::udp::socket socket_;
  boost::asio::steady_timer timer_;
  std::array<std::uint8_t, 2048> rx_{};
  boost::asio::ip::udp::endpoint rx_from_;
  std::uint16_t port_ = 0;

  // Shared between the threads (lock-free).
  SeqlockBox<InputSample> reference_, leader_;  // the newest REFERENCE, LEADER_STATE
  SpscQueue<Command, 64> commands_;
  SpscQueue<OperatorEstop, 16> operator_estops_;
  std::mutex send_mutex_;  // a datagram's seq (channel_.seal) and its sendto, in order
  std::atomic<std::uint32_t> robot_id_{0};
  std::atomic<std::int64_t> rtt_ns_{0}, offset_ns_{0};
  std::atomic<bool> running_{false};
  std::atomic<std::uint8_t> mode_{0}, stop_reason_{0};  // published by the control thread
  SeqlockBox<DriveNote> drive_note_;                     // published by the control thread
  std::atomic<unsigned> resyncs_{0};                     // RobotAgent::resync calls
  // Wakes a control thread that waits for its leader's state of the tick (await_leader): the
  // network thread notifies it after each LEADER_STATE it stores.
  std::mutex leader_mx_;
  std::condition_variable leader_cv_;
  DaemonCounters counters_;

  // Network thread only.
  ClockSync clock_;
  std::int64_t last_pong_ns_ = 0;
  std::uint32_t ping_id_ = 0;
  protocol::Secret secret_{};  // drawn at construction, in every HELLO (docs/protocol.md)
  HelloSchedule hello_;
  bool told_silent_ = false;
  CommandFilter commands_seen_;
  InputFilter inputs_seen_;
  std::uint8_t logged_mode_ = 0;
  unsigned logged_note_ = 0, logged_resyncs_ = 0;

  std::thread control_;
};

}  // namespace testbed::robot
