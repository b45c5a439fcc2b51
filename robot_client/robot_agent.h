// One robot's control logic, run by the control loop once per period: commands from
// the server, the mode machine (running / holding / stopped / estopped), odometry,
// the leader–follower law, and the STATE report. No threads, clocks or sockets here:
// the loop passes the time in, so tests drive it on simulated time.
#pragma once

#include <cstdint>
#include <optional>

#include "control/controller.h"
#include "control/odometry.h"
#include "protocol/messages.h"
#include "robot_client/drive.h"
#include "robot_client/input.h"

namespace testbed::robot {

enum class CommandKind : std::uint8_t { kAssign, kStart, kStop, kEstop };

struct Command {
  CommandKind kind = CommandKind::kStop;
  protocol::Assign assign;  // kAssign
  protocol::Start start;    // kStart
  std::uint32_t experiment = 0;  // kStop
  std::uint32_t seq = 0;         // header seq of the datagram, for the ACK
};

// Defaults of a daemon before any ASSIGN.
struct AgentDefaults {
  control::RobotParams params;  // the robot's own parameters
  int control_rate = 100;       // [Hz]
  int report_rate = 50;         // [Hz]
};

// Time constant of the controlled stop: v and ω decay like e^{−t/τ} [s].
inline constexpr double kStopTimeConstant = 0.08;

struct TickOutput {
  control::WheelTorques tau;          // to apply now
  bool report_due = false;            // send `state` now
  protocol::State state;              // filled when report_due
};

class RobotAgent {
 public:
  RobotAgent(const AgentDefaults& defaults, Drive& drive);

  // Applies a server command (on the control thread, between ticks). An ASSIGN that
  // cannot be taken (bad parameters, a time scale a hardware robot refuses) returns false.
  bool handle(const Command& c);

  // One control period. `input` is the newest leader information.
  TickOutput tick(const InputSample& input);

  protocol::Mode mode() const { return mode_; }
  protocol::StopReason stop_reason() const { return stop_reason_; }
  double time() const { return static_cast<double>(k_) / rate_; }  // experiment time [s]
  int control_rate() const { return rate_; }
  double time_scale() const { return time_scale_; }
  std::uint32_t experiment() const { return experiment_; }
  std::int64_t start_time_ns() const { return start_ns_; }  // daemon clock at t = 0

  // Set by the loop.
  void set_clock(std::int64_t rtt_ns, std::int64_t offset_ns) { rtt_ns_ = rtt_ns, offset_ns_ = offset_ns; }
  void count_overrun() { ++overruns_; }
  void note_exec_time(double us) { exec_max_us_ = std::max(exec_max_us_, us); }

 private:
  bool usable(const InputSample& in) const;
  void update_mode(const InputSample& in);
  control::ControlOutput compute(const InputSample& in, const control::RobotState& s);
  control::BodyInputs controlled_stop(const control::RobotState& s) const;
  void fill_state(protocol::State& st, const control::RobotState& s, const DriveReading& r,
                  const InputSample& in) const;

  AgentDefaults defaults_;
  Drive& drive_;
  control::RobotParams params_;
  control::FollowerConfig follower_;
  control::OdometryEstimator estimate_;
  std::uint32_t experiment_ = 0;
  bool leader_is_robot_ = false;
  std::uint32_t leader_id_ = 0;
  int rate_ = 100, report_rate_ = 50;
  double hold_timeout_ = 0.25, stop_timeout_ = 1.0;
  double time_scale_ = 1;
  std::int64_t start_ns_ = 0;
  protocol::Mode mode_ = protocol::Mode::kIdle;
  protocol::StopReason stop_reason_ = protocol::StopReason::kNone;
  bool started_ = false;
  long k_ = 0;               // ticks since START (or since boot when idle)
  long since_report_ = 0;
  std::uint32_t used_seq_ = 0;
  std::int64_t used_arrival_ns_ = 0;
  double used_t_ = 0;
  control::ControlOutput last_out_;
  std::uint32_t overruns_ = 0;
  double exec_max_us_ = 0;
  std::int64_t rtt_ns_ = 0, offset_ns_ = 0;
};

}  // namespace testbed::robot
