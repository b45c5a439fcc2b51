// The testbed's UDP protocol: messages between the command server and robot daemons.
// Byte-by-byte layout in docs/protocol.md. Every datagram is a 24-byte header and one
// message body of a fixed layout; all integers and IEEE-754 doubles little-endian.
// Units are SI, angles radians, frames REP-103 (as everywhere in the project).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <variant>

#include "protocol/wire.h"

namespace testbed::protocol {

inline constexpr std::uint16_t kMagic = 0x5446;  // bytes 'F' 'T'
inline constexpr std::uint8_t kVersion = 2;  // 2: HELLO carries the daemon's secret
inline constexpr std::size_t kHeaderSize = 24;
inline constexpr std::size_t kMaxDatagram = 1200;  // never larger: fits any Ethernet MTU
inline constexpr std::uint32_t kServerId = 0;      // sender id of the server
// Sender id of an operator's tool (testbed-estop): it sends only ESTOP, to the server or
// straight to daemons (docs/protocol.md, "E-STOP without HTTP").
inline constexpr std::uint32_t kOperatorId = 0xFFFF'FFFF;
inline constexpr std::size_t kNameMax = 32;
inline constexpr std::size_t kSecretSize = 16;

using Name = FixedString<kNameMax>;
// A daemon process's secret: 16 random bytes drawn at its start, sent in every HELLO. The
// server remembers it with the name and gives the name back only to a HELLO that carries
// it (docs/protocol.md, "Who is a robot").
using Secret = std::array<std::uint8_t, kSecretSize>;

enum class MsgType : std::uint8_t {
  kHello = 1,
  kWelcome = 2,
  kAssign = 3,
  kStart = 4,
  kStop = 5,
  kEstop = 6,
  kAck = 7,
  kReference = 8,
  kLeaderState = 9,
  kState = 10,
  kPing = 11,
  kPong = 12,
  kEstopReport = 13,
};
const char* to_string(MsgType t);

enum class PlantKind : std::uint8_t { kSim = 0, kHardware = 1 };
const char* to_string(PlantKind k);

// What a daemon's controller is doing.
enum class Mode : std::uint8_t {
  kIdle = 0,      // no experiment assigned: zero torque
  kAssigned = 1,  // assigned, waiting for START: zero torque
  kRunning = 2,   // following its leader on fresh data
  kHolding = 3,   // no fresh data for hold_timeout: extrapolating the last one
  kStopped = 4,   // controlled stop (STOP, stop_timeout, or end); resumes on fresh data after a timeout
  kEstopped = 5,  // ESTOP: zero torque until the next ASSIGN
  kFault = 6,     // the drive reports a fault (hardware): zero torque; the mode it had
                  // comes back when the drive does (docs/hardware.md)
  kRejoining = 7, // back from holding, a timeout stop or a stall of its process, far from
                  // its slot: following within the robot's motion limits until it is near
};
const char* to_string(Mode m);

enum class StopReason : std::uint8_t { kNone = 0, kCommand = 1, kTimeout = 2, kEstop = 3 };
const char* to_string(StopReason r);

struct Header {
  std::uint16_t magic = kMagic;
  std::uint8_t version = kVersion;
  MsgType type = MsgType::kPing;
  std::uint16_t body_length = 0;  // bytes after the header
  std::uint16_t flags = 0;        // reserved, 0
  std::uint32_t sender = 0;       // robot id from WELCOME; 0 = server (or a daemon before WELCOME)
  std::uint32_t seq = 0;          // per sender, +1 for every datagram it sends
  std::int64_t send_time_ns = 0;  // sender's monotonic clock at sending [ns]

  template <class Ar>
  void fields(Ar& ar) {
    ar(magic), ar(version), ar(type), ar(body_length), ar(flags), ar(sender), ar(seq), ar(send_time_ns);
  }
};

struct WireRobotParams {
  double m = 0, J = 0, eta = 0, gamma = 0, l = 0, r = 0;  // as control::RobotParams
  double max_torque = 0;                                   // [N m]; 0 = no limit
  double max_speed = 0, max_accel = 0;                     // [m/s], [m/s²]
  double max_omega = 0, max_alpha = 0;                     // [rad/s], [rad/s²]
  template <class Ar>
  void fields(Ar& ar) {
    ar(m), ar(J), ar(eta), ar(gamma), ar(l), ar(r), ar(max_torque), ar(max_speed), ar(max_accel),
        ar(max_omega), ar(max_alpha);
  }
};

// daemon → server, repeated until WELCOME.
struct Hello {
  static constexpr MsgType kType = MsgType::kHello;
  Name name;
  PlantKind plant = PlantKind::kSim;
  WireRobotParams params;          // the daemon's own robot
  std::uint16_t control_rate = 0;  // its default control rate [Hz]
  std::uint16_t report_rate = 0;   // its default report rate [Hz]
  Secret secret{};                 // random, drawn once per daemon process
  template <class Ar>
  void fields(Ar& ar) {
    ar(name), ar(plant), params.fields(ar), ar(control_rate), ar(report_rate), ar(secret);
  }
};

enum class WelcomeStatus : std::uint8_t { kOk = 0, kNameInUse = 1, kFull = 2 };

// server → daemon.
struct Welcome {
  static constexpr MsgType kType = MsgType::kWelcome;
  std::uint32_t robot_id = 0;  // the daemon's sender id from now on
  WelcomeStatus status = WelcomeStatus::kOk;
  template <class Ar>
  void fields(Ar& ar) {
    ar(robot_id), ar(status);
  }
};

// server → daemon: the agent it plays in an experiment. ACKed.
struct Assign {
  static constexpr MsgType kType = MsgType::kAssign;
  std::uint32_t experiment = 0;
  Name agent;                       // agent id in the scenario
  std::uint8_t leader_is_robot = 0; // 0: the virtual reference; 1: robot leader_id
  std::uint32_t leader_id = 0;      // robot id of the leader daemon
  Name leader_name;
  double lx_off = 0, ly_off = 0;    // [m]
  std::uint8_t ly_comp = 0;         // control::LyCompMode
  std::uint8_t ly_derivatives = 0;
  double Ke = 0, Kz = 0, L = 0;
  std::uint16_t control_rate = 0;   // [Hz] of experiment time
  std::uint16_t report_rate = 0;    // [Hz] of experiment time
  double hold_timeout = 0, stop_timeout = 0;  // [s] of experiment time
  std::uint8_t has_sim = 0;         // 1: sim plants take the parameters and start below
  WireRobotParams sim_params;
  double start_x = 0, start_y = 0, start_theta = 0;
  std::uint8_t has_odometry = 0;    // 1: sim plants run the controller on odometry
  std::uint32_t ticks_per_rev = 0;
  double zeta = 0, noise = 0;
  std::uint64_t seed = 0;
  std::uint32_t fix_every = 0;
  template <class Ar>
  void fields(Ar& ar) {
    ar(experiment), ar(agent), ar(leader_is_robot), ar(leader_id), ar(leader_name), ar(lx_off),
        ar(ly_off), ar(ly_comp), ar(ly_derivatives), ar(Ke), ar(Kz), ar(L), ar(control_rate),
        ar(report_rate), ar(hold_timeout), ar(stop_timeout), ar(has_sim), sim_params.fields(ar),
        ar(start_x), ar(start_y), ar(start_theta), ar(has_odometry), ar(ticks_per_rev), ar(zeta),
        ar(noise), ar(seed), ar(fix_every);
  }
};

// server → daemon. ACKed.
struct Start {
  static constexpr MsgType kType = MsgType::kStart;
  std::uint32_t experiment = 0;
  std::int64_t start_time_ns = 0;  // server clock at experiment time 0
  double time_scale = 1;           // experiment seconds per wall second
  template <class Ar>
  void fields(Ar& ar) {
    ar(experiment), ar(start_time_ns), ar(time_scale);
  }
};

struct Stop {
  static constexpr MsgType kType = MsgType::kStop;
  std::uint32_t experiment = 0;
  template <class Ar>
  void fields(Ar& ar) {
    ar(experiment);
  }
};

struct Estop {
  static constexpr MsgType kType = MsgType::kEstop;
  std::uint8_t reserved = 0;
  template <class Ar>
  void fields(Ar& ar) {
    ar(reserved);
  }
};

// server → the operator's tool that sent it an ESTOP (sender kOperatorId): what came of
// it. One at once (done 0), one when every daemon has ACKed or its resends gave up (done 1).
struct EstopReport {
  static constexpr MsgType kType = MsgType::kEstopReport;
  std::uint32_t acked_seq = 0;  // header seq of the (first) ESTOP answered
  std::uint32_t robots = 0;     // daemons the server sent ESTOP to
  std::uint32_t acked = 0;      // of those, the ones that ACKed it
  std::uint8_t done = 0;        // 1: final
  template <class Ar>
  void fields(Ar& ar) {
    ar(acked_seq), ar(robots), ar(acked), ar(done);
  }
};

// Any status but kOk is a refusal; from 2 on, it says why (an ASSIGN's values out of the
// daemon's bounds: docs/scenarios.md, "Bounds").
enum class AckStatus : std::uint8_t {
  kOk = 0,
  kRefused = 1,          // no reason given (a START or STOP it cannot take, say)
  kBadLaw = 2,           // gains, offsets or compensation
  kBadRobot = 3,         // robot parameters or odometry
  kBadRate = 4,          // control or report rate
  kBadTimeouts = 5,      // hold_timeout, stop_timeout
};
// "refused: hold_timeout or stop_timeout out of range", ...; "ok" for kOk.
const char* to_string(AckStatus s);

struct Ack {
  static constexpr MsgType kType = MsgType::kAck;
  MsgType acked_type = MsgType::kAssign;
  std::uint32_t acked_seq = 0;  // header seq of the datagram acknowledged
  AckStatus status = AckStatus::kOk;
  template <class Ar>
  void fields(Ar& ar) {
    ar(acked_type), ar(acked_seq), ar(status);
  }
};

// server → daemons following the virtual leader, at the stream rate.
struct Reference {
  static constexpr MsgType kType = MsgType::kReference;
  std::uint32_t experiment = 0;
  double t = 0;                              // experiment time [s]
  std::array<double, 2> p{}, dp{}, ddp{}, d3p{};  // pd and derivatives, {U}
  double vd = 0, omegad = 0;                 // Vd [m/s], ωd [rad/s]
  double vd_dot = 0, omegad_dot = 0, vd_ddot = 0, omegad_ddot = 0;
  template <class Ar>
  void fields(Ar& ar) {
    ar(experiment), ar(t), ar(p), ar(dp), ar(ddp), ar(d3p), ar(vd), ar(omegad), ar(vd_dot),
        ar(omegad_dot), ar(vd_ddot), ar(omegad_ddot);
  }
};

// server → a follower of a robot: its leader's STATE, relayed as it arrives.
struct LeaderState {
  static constexpr MsgType kType = MsgType::kLeaderState;
  std::uint32_t experiment = 0;
  std::uint32_t leader_id = 0;
  std::uint32_t source_seq = 0;  // header seq of the leader's STATE
  double t = 0;                  // the leader's experiment time [s]
  double x = 0, y = 0, theta = 0, v = 0, omega = 0, v_dot = 0, omega_dot = 0;
  template <class Ar>
  void fields(Ar& ar) {
    ar(experiment), ar(leader_id), ar(source_seq), ar(t), ar(x), ar(y), ar(theta), ar(v), ar(omega),
        ar(v_dot), ar(omega_dot);
  }
};

// daemon → server at the report rate (and at a low rate when idle).
struct State {
  static constexpr MsgType kType = MsgType::kState;
  std::uint32_t experiment = 0;
  double t = 0;                    // daemon's experiment time [s]
  Mode mode = Mode::kIdle;
  StopReason stop_reason = StopReason::kNone;
  double x = 0, y = 0, theta = 0;  // pose the controller used
  std::uint8_t has_true_pose = 0;  // simulated plants: the true pose follows
  double true_x = 0, true_y = 0, true_theta = 0;
  double v = 0, omega = 0, v_dot = 0, omega_dot = 0;
  double ex = 0, ey = 0;           // tracking error, body frame [m]
  double u1 = 0, u2 = 0, tau_r = 0, tau_l = 0;
  std::uint32_t input_seq = 0;     // header seq of the REFERENCE/LEADER_STATE used
  std::int64_t input_arrival_ns = 0;  // its arrival, daemon clock
  double input_age = 0;            // experiment time since that input's t [s]
  std::uint32_t overruns = 0;      // control ticks that missed their deadline, total
  std::uint32_t ticks = 0;         // control ticks run in this experiment
  double exec_time_max_us = 0;     // longest tick computation since the last report [µs]
  std::int64_t rtt_ns = 0;         // round-trip time to the server (min-RTT filter)
  std::int64_t clock_offset_ns = 0;  // server clock − daemon clock
  template <class Ar>
  void fields(Ar& ar) {
    ar(experiment), ar(t), ar(mode), ar(stop_reason), ar(x), ar(y), ar(theta), ar(has_true_pose),
        ar(true_x), ar(true_y), ar(true_theta), ar(v), ar(omega), ar(v_dot), ar(omega_dot), ar(ex),
        ar(ey), ar(u1), ar(u2), ar(tau_r), ar(tau_l), ar(input_seq), ar(input_arrival_ns),
        ar(input_age), ar(overruns), ar(ticks), ar(exec_time_max_us), ar(rtt_ns),
        ar(clock_offset_ns);
  }
};

struct Ping {
  static constexpr MsgType kType = MsgType::kPing;
  std::uint32_t ping_id = 0;
  template <class Ar>
  void fields(Ar& ar) {
    ar(ping_id);
  }
};

// The PONG's header send_time_ns is t3 (server send).
struct Pong {
  static constexpr MsgType kType = MsgType::kPong;
  std::uint32_t ping_id = 0;
  std::int64_t ping_send_ns = 0;  // t1: the PING's send time, echoed
  std::int64_t ping_recv_ns = 0;  // t2: its arrival at the server, server clock
  template <class Ar>
  void fields(Ar& ar) {
    ar(ping_id), ar(ping_send_ns), ar(ping_recv_ns);
  }
};

using Message = std::variant<Hello, Welcome, Assign, Start, Stop, Estop, Ack, Reference,
                             LeaderState, State, Ping, Pong, EstopReport>;

enum class DecodeError {
  kNone = 0,
  kTooShort,        // smaller than a header
  kTooLong,         // larger than kMaxDatagram
  kBadMagic,
  kBadVersion,
  kUnknownType,
  kLengthMismatch,  // header body_length differs from the datagram
  kBadBody,         // body shorter or longer than the message's layout
  kBadField,        // a value out of range (an enum, a non-finite number)
};
const char* to_string(DecodeError e);

struct Decoded {
  DecodeError error = DecodeError::kNone;
  Header header;
  Message message;
  bool ok() const { return error == DecodeError::kNone; }
};

// Decodes one datagram. Never reads outside `datagram`; never throws.
Decoded decode(std::span<const std::uint8_t> datagram);

// Encodes header fields (type and body_length are filled in) and `msg` into `out`.
// Returns the datagram size, or 0 if `out` is too small.
std::size_t encode(const Header& header, const Message& msg, std::span<std::uint8_t> out);

// Size of a message's body on the wire.
std::size_t body_size(const Message& msg);

}  // namespace testbed::protocol
