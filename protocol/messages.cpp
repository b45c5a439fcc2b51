#include "protocol/messages.h"

#include <cmath>

namespace testbed::protocol {
namespace {

// A Reader that also rejects non-finite doubles and out-of-range enums.
class CheckedReader {
 public:
  explicit CheckedReader(std::span<const std::uint8_t> b) : r_(b) {}
  void operator()(double& v) {
    r_(v);
    if (!std::isfinite(v)) bad_ = true;
  }
  void operator()(MsgType& v) { enum_in(v, 1, 13); }
  void operator()(PlantKind& v) { enum_in(v, 0, 1); }
  void operator()(Mode& v) { enum_in(v, 0, 7); }
  void operator()(StopReason& v) { enum_in(v, 0, 3); }
  void operator()(WelcomeStatus& v) { enum_in(v, 0, 2); }
  void operator()(AckStatus& v) { enum_in(v, 0, 5); }
  template <class T>
  void operator()(T& v) {
    r_(v);
  }
  template <class T, std::size_t N>
  void operator()(std::array<T, N>& a) {
    for (T& v : a) (*this)(v);
  }
  bool bad_field() const { return bad_; }
  bool ok() const { return r_.ok(); }
  std::size_t remaining() const { return r_.remaining(); }

 private:
  template <class E>
  void enum_in(E& v, int lo, int hi) {
    r_(v);
    const int raw = static_cast<int>(v);
    if (raw < lo || raw > hi) bad_ = true;
  }
  Reader r_;
  bool bad_ = false;
};

template <class M>
Decoded decode_body(const Header& h, std::span<const std::uint8_t> body) {
  Decoded d;
  d.header = h;
  M m;
  CheckedReader r(body);
  m.fields(r);
  if (!r.ok() || r.remaining() != 0) {
    d.error = DecodeError::kBadBody;
  } else if (r.bad_field()) {
    d.error = DecodeError::kBadField;
  } else {
    d.message = m;
  }
  return d;
}

struct SizeCounter {
  std::size_t n = 0;
  template <class T>
    requires std::is_arithmetic_v<T> || std::is_enum_v<T>
  void operator()(const T&) {
    n += sizeof(T);
  }
  template <std::size_t N>
  void operator()(const FixedString<N>& s) {
    n += 1 + s.size;
  }
  template <class T, std::size_t N>
  void operator()(const std::array<T, N>&) {
    n += sizeof(T) * N;
  }
};

}  // namespace

const char* to_string(MsgType t) {
  switch (t) {
    case MsgType::kHello: return "HELLO";
    case MsgType::kWelcome: return "WELCOME";
    case MsgType::kAssign: return "ASSIGN";
    case MsgType::kStart: return "START";
    case MsgType::kStop: return "STOP";
    case MsgType::kEstop: return "ESTOP";
    case MsgType::kAck: return "ACK";
    case MsgType::kReference: return "REFERENCE";
    case MsgType::kLeaderState: return "LEADER_STATE";
    case MsgType::kState: return "STATE";
    case MsgType::kPing: return "PING";
    case MsgType::kPong: return "PONG";
    case MsgType::kEstopReport: return "ESTOP_REPORT";
  }
  return "?";
}

const char* to_string(PlantKind k) { return k == PlantKind::kSim ? "sim" : "hardware"; }

const char* to_string(Mode m) {
  switch (m) {
    case Mode::kIdle: return "idle";
    case Mode::kAssigned: return "assigned";
    case Mode::kRunning: return "running";
    case Mode::kHolding: return "holding";
    case Mode::kStopped: return "stopped";
    case Mode::kEstopped: return "estopped";
    case Mode::kFault: return "fault";
    case Mode::kRejoining: return "rejoining";
  }
  return "?";
}

const char* to_string(StopReason r) {
  switch (r) {
    case StopReason::kNone: return "none";
    case StopReason::kCommand: return "command";
    case StopReason::kTimeout: return "timeout";
    case StopReason::kEstop: return "estop";
  }
  return "?";
}

const char* to_string(AckStatus s) {
  switch (s) {
    case AckStatus::kOk: return "ok";
    case AckStatus::kRefused: return "refused (no reason given)";
    case AckStatus::kBadLaw: return "refused: gains, offsets or compensation out of range";
    case AckStatus::kBadRobot: return "refused: robot parameters or odometry out of range";
    case AckStatus::kBadRate: return "refused: control or report rate out of range";
    case AckStatus::kBadTimeouts: return "refused: hold_timeout or stop_timeout out of range";
  }
  return "?";
}

const char* to_string(DecodeError e) {
  switch (e) {
    case DecodeError::kNone: return "ok";
    case DecodeError::kTooShort: return "shorter than a header";
    case DecodeError::kTooLong: return "larger than the maximum datagram";
    case DecodeError::kBadMagic: return "bad magic";
    case DecodeError::kBadVersion: return "unsupported version";
    case DecodeError::kUnknownType: return "unknown message type";
    case DecodeError::kLengthMismatch: return "length field does not match the datagram";
    case DecodeError::kBadBody: return "body does not match the message layout";
    case DecodeError::kBadField: return "field out of range";
  }
  return "?";
}

std::size_t body_size(const Message& msg) {
  return std::visit(
      [](const auto& m) {
        SizeCounter c;
        const_cast<std::decay_t<decltype(m)>&>(m).fields(c);
        return c.n;
      },
      msg);
}

std::size_t encode(const Header& header, const Message& msg, std::span<std::uint8_t> out) {
  Header h = header;
  h.magic = kMagic;
  h.version = kVersion;
  h.type = std::visit([](const auto& m) { return std::decay_t<decltype(m)>::kType; }, msg);
  const std::size_t body = body_size(msg);
  if (kHeaderSize + body > kMaxDatagram || kHeaderSize + body > out.size()) return 0;
  h.body_length = static_cast<std::uint16_t>(body);
  Writer w(out);
  h.fields(w);
  std::visit([&](const auto& m) { const_cast<std::decay_t<decltype(m)>&>(m).fields(w); }, msg);
  return w.ok() ? w.size() : 0;
}

Decoded decode(std::span<const std::uint8_t> dgram) {
  Decoded d;
  if (dgram.size() < kHeaderSize) return d.error = DecodeError::kTooShort, d;
  if (dgram.size() > kMaxDatagram) return d.error = DecodeError::kTooLong, d;
  Header h;
  Reader r(dgram.first(kHeaderSize));
  h.fields(r);
  if (h.magic != kMagic) return d.error = DecodeError::kBadMagic, d;
  if (h.version != kVersion) return d.error = DecodeError::kBadVersion, d;
  if (h.body_length != dgram.size() - kHeaderSize) return d.error = DecodeError::kLengthMismatch, d;
  const auto body = dgram.subspan(kHeaderSize);
  switch (h.type) {
    case MsgType::kHello: return decode_body<Hello>(h, body);
    case MsgType::kWelcome: return decode_body<Welcome>(h, body);
    case MsgType::kAssign: return decode_body<Assign>(h, body);
    case MsgType::kStart: return decode_body<Start>(h, body);
    case MsgType::kStop: return decode_body<Stop>(h, body);
    case MsgType::kEstop: return decode_body<Estop>(h, body);
    case MsgType::kAck: return decode_body<Ack>(h, body);
    case MsgType::kReference: return decode_body<Reference>(h, body);
    case MsgType::kLeaderState: return decode_body<LeaderState>(h, body);
    case MsgType::kState: return decode_body<State>(h, body);
    case MsgType::kPing: return decode_body<Ping>(h, body);
    case MsgType::kPong: return decode_body<Pong>(h, body);
    case MsgType::kEstopReport: return decode_body<EstopReport>(h, body);
  }
  d.header = h;
  d.error = DecodeError::kUnknownType;
  return d;
}

}  // namespace testbed::protocol
