// One robot's control logic, run by the control loop once per period: commands from
// the server, the mode machine (running / holding / stopped / estopped), odometry,
// the leader–follower law, and the STATE report. No threads, clocks or sockets here:
// the loop passes the time in, so tests drive it on simulated time.
#pragma once

#include <concepts>
#include <cstdint>
#include <optional>
#include <string>

#include "control/controller.h"
#include "control/odometry.h"
#include "protocol/messages.h"
#include "robot_client/drive.h"
#include "robot_client/input.h"
#include "robot_client/link_latency.h"
#include "robot_client/simulation.h"

namespace testbed::robot {

enum class CommandKind : std::uint8_t { kAssign, kStart, kStop, kEstop };

struct Command {
  CommandKind kind = CommandKind::kStop;
  protocol::Assign assign;  // kAssign
  protocol::Start start;    // kStart
  std::uint32_t experiment = 0;  // kStop
  std::uint32_t seq = 0;         // header seq of the datagram, for the ACK
  std::int64_t now_ns = 0;       // daemon clock when the loop hands it over (kStart)
};

// Defaults of a daemon before any ASSIGN.
struct AgentDefaults {
  control::RobotParams params;  // the robot's own parameters
  int control_rate = 100;       // [Hz]
  int report_rate = 50;         // [Hz]
};

// Time constant of the controlled stop: v and ω decay like e^{−t/τ} [s].
inline constexpr double kStopTimeConstant = 0.08;

// A robot back from a timeout stop, or back from a stall of its process or a late START
// with |e| above this, rejoins its slot within its motion limits (mode `rejoining`) until
// |e| is below it again and the law asks for no more than the limits allow [m]. (Back from
// holding it followed its extrapolated leader all along: no rejoin.)
inline constexpr double kRejoinError = 0.05;
// ... and has stayed so for this long [s of experiment time]: a follower of a robot whose
// leader rejoins too is near its slot at first, and needs its limits as the leader speeds up.
inline constexpr double kRejoinSettle = 1.0;

// A law asking for more linear [m/s²] or angular [rad/s²] acceleration than this, 100 g,
// has diverged or been given absurd data: the robot faults (RobotAgent::law_fault).
inline constexpr double kLawAccelBound = 1000;

struct TickOutput {
  control::WheelTorques tau;          // to apply now
  bool report_due = false;            // send `state` now
  protocol::State state;              // filled when report_due
};

class RobotAgent {
 public:
  // `simulation`: the drive's plant is simulated (SimDrive is both); none for hardware.
  RobotAgent(const AgentDefaults& defaults, Drive& drive, Simulation* simulation = nullptr);
  template <class SimulatedDrive>
  requires std::derived_from<SimulatedDrive, Drive> && std::derived_from<SimulatedDrive, Simulation>
  RobotAgent(const AgentDefaults& defaults, SimulatedDrive& drive)
      : RobotAgent(defaults, drive, &drive) {}

  // Applies a server command (on the control thread, between ticks). An ASSIGN that
  // cannot be taken (bad parameters, a time scale a hardware robot refuses) returns false.
  // An ASSIGN of the experiment it already plays is a resend, or changes only whom it
  // follows and how (leader, offsets, compensation, gains; leader_loss "reference"): its
  // plant, pose, clock and mode stay. A START handled after its t = 0 starts at the
  // experiment's current time (Command::now_ns).
  bool handle(const Command& c);
  // Why the last handle() returned false, as its ACK says it (kRefused: no reason given).
  protocol::AckStatus refusal() const { return refusal_; }

  // One control period. `input` is the newest leader information.
  TickOutput tick(const InputSample& input);

  // A time jump: the loop found itself `now_ns` (daemon clock) far past the next tick's
  // deadline (the process was stopped, or the machine stalled). A started agent moves its
  // experiment time on to the tick due now at once, as a START handled late does, so that
  // it reports, and judges the age of its inputs, on the experiment's time. A simulated
  // plant coasts through the gap under zero torque, as a real robot does once its board's
  // command watchdog has cut the motors (docs/hardware.md); a real one's encoders tell the
  // odometry where it went. Then it rejoins (kRejoinError). False if not started.
  bool resync(std::int64_t now_ns);

  // The mode the state machine is in; reported() is what STATE says (rejoining, fault).
  protocol::Mode mode() const { return mode_; }
  protocol::Mode reported_mode() const;
  bool rejoining() const { return rejoining_; }
  protocol::StopReason stop_reason() const { return stop_reason_; }
  double time() const { return static_cast<double>(k_) / rate_; }  // experiment time [s]
  int control_rate() const { return rate_; }
  double time_scale() const { return time_scale_; }
  std::uint32_t experiment() const { return experiment_; }
  std::int64_t start_time_ns() const { return start_ns_; }  // daemon clock at t = 0
  std::int64_t tick_deadline_ns() const;  // daemon clock at which the next tick is due
  // It follows a robot (LEADER_STATE), or else the reference (REFERENCE).
  bool follows_robot() const { return leader_is_robot_; }
  // The drive at the last tick: a fault (zero torque was applied) and why; fault onsets so far.
  bool drive_fault() const { return drive_fault_; }
  // The law gave a non-finite input or error, or asked for accelerations no robot has
  // (kLawAccelBound): zero torque and STATE mode `fault` until the next ASSIGN. Why, if so.
  bool law_fault() const { return !law_fault_.empty(); }
  const std::string& law_fault_reason() const { return law_fault_; }
  DriveStatus drive_status() const { return drive_status_; }
  // The words of the last fault the drive reported ("" if none yet), built when asked.
  std::string drive_fault_reason() const { return drive_.describe(last_fault_); }
  std::uint32_t drive_faults() const { return faults_; }

  // Set by the loop.
  // The clock filter's figures; once started, t = 0 moves with the offset estimate, so that
  // the loop can keep its ticks on the server's clock as the estimate improves.
  void set_clock(std::int64_t rtt_ns, std::int64_t offset_ns) {
    rtt_ns_ = rtt_ns, offset_ns_ = offset_ns;
    if (started_) start_ns_ = start_server_ns_ - offset_ns;
  }
  bool started() const { return started_; }
  void count_overrun() { ++overruns_; }
  void note_exec_time(double us) { exec_max_us_ = std::max(exec_max_us_, us); }

 private:
  bool retarget(const protocol::Assign& a);
  bool usable(const InputSample& in) const;
  bool current(const InputSample& in) const;  // usable, and of the stream waited for
  void update_mode(const InputSample& in);
  // Enters or leaves `rejoining` after the law gave `out` in mode_ (was: the mode before).
  void update_rejoin(protocol::Mode was, bool law_used);
  control::ControlOutput compute(const InputSample& in, const control::RobotState& s);
  control::BodyInputs controlled_stop(const control::RobotState& s) const;
  void fill_state(protocol::State& st, const control::RobotState& s, const InputSample& in) const;

  AgentDefaults defaults_;
  Drive& drive_;
  Simulation* simulation_;  // none: a real robot
  control::RobotParams params_;
  control::FollowerConfig follower_;
  control::OdometryEstimator estimate_;
  std::uint32_t experiment_ = 0;
  bool leader_is_robot_ = false;
  std::uint32_t leader_id_ = 0;
  int rate_ = 100, report_rate_ = 50;
  double hold_timeout_ = 0.25, stop_timeout_ = 1.0;
  double time_scale_ = 1;
  std::int64_t start_ns_ = 0;         // daemon clock at t = 0
  std::int64_t start_server_ns_ = 0;  // server clock at t = 0 (START)
  protocol::Mode mode_ = protocol::Mode::kIdle;
  protocol::StopReason stop_reason_ = protocol::StopReason::kNone;
  bool started_ = false;
  long k_ = 0;               // ticks since t = 0 of the experiment (or since boot when idle)
  double waiting_since_ = 0;  // experiment time of START or of a change of leader [s]
  double fresh_since_ = -1, followable_since_ = -1;  // see update_mode; −1: not now [s]
  LinkLatency latency_;      // of the input stream
  std::uint32_t seen_seq_ = 0;  // the newest input seen
  long since_report_ = 0;
  std::uint32_t used_seq_ = 0;
  std::int64_t used_arrival_ns_ = 0;
  double used_t_ = 0;
  control::ControlOutput last_out_;
  std::uint32_t overruns_ = 0;
  double exec_max_us_ = 0;
  std::int64_t rtt_ns_ = 0, offset_ns_ = 0;
  bool drive_fault_ = false;
  DriveStatus drive_status_ = DriveStatus::kOk;
  DriveStatus last_fault_ = DriveStatus::kOk;  // the last status other than kOk
  // Rejoining: the law's inputs pass through control::limit_motion. rejoin_armed_: back
  // from holding, a timeout stop or a resync, and not yet judged near its slot.
  bool rejoining_ = false, rejoin_armed_ = false;
  double rejoin_near_since_ = -1;
  long coast_ticks_ = 0;       // control periods the drive coasts through at the next tick  //
                               // experiment time since which it has been near and unlimited
  std::uint32_t rejoins_ = 0;  // entries into rejoining so far
  std::uint32_t faults_ = 0;
  std::string law_fault_;  // empty: none
  protocol::AckStatus refusal_ = protocol::AckStatus::kRefused;
};

}  // namespace testbed::robot
