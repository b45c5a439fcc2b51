// Writes the seed corpus of fuzz_protocol_decoder: one valid datagram of every message
// type with plausible values (names of every length class), as DIR/NN_TYPE[_what].bin.
//   build-fuzz/tests/fuzz/make_protocol_corpus tests/fuzz/corpus/protocol
// The files are committed; tests/protocol/fuzz_regression_test.cpp checks that each still
// decodes and re-encodes to its bytes, so a change of the wire format shows here.
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "protocol/messages.h"

namespace {

using namespace testbed::protocol;

const WireRobotParams kAgent1{27, 1.42, 18.0, 9.47, 0.23, 0.101, 5.0, 1.0, 0.5, 2.0, 3.0};

Header header(std::uint32_t sender, std::uint32_t seq) {
  Header h;
  h.sender = sender;
  h.seq = seq;
  h.send_time_ns = 1'234'567'890'123 + seq * 20'000'000LL;
  return h;
}

int write(const std::filesystem::path& dir, const std::string& name, const Header& h,
          const Message& m) {
  std::array<std::uint8_t, kMaxDatagram> buf{};
  const std::size_t n = encode(h, m, buf);
  if (n == 0) {
    std::fprintf(stderr, "make_protocol_corpus: %s does not encode\n", name.c_str());
    return 1;
  }
  std::ofstream(dir / (name + ".bin"), std::ios::binary)
      .write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(n));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_protocol_corpus DIR\n");
    return 2;
  }
  const std::filesystem::path dir = argv[1];
  std::filesystem::create_directories(dir);
  int failed = 0;

  Hello hello;
  hello.name = Name("a1");
  hello.params = kAgent1;
  hello.control_rate = 100;
  hello.report_rate = 50;
  hello.secret = {0x9f, 0x3c, 0x51, 0x07, 0xe2, 0x6a, 0xd4, 0x18, 0x73, 0xb5, 0x2e, 0xc9, 0x40, 0x8d, 0x66, 0xf1};
  failed += write(dir, "01_hello", header(0, 1), hello);
  hello.name = Name("");
  hello.plant = PlantKind::kHardware;
  hello.params.max_torque = 0;
  failed += write(dir, "01_hello_empty_name", header(0, 2), hello);

  failed += write(dir, "02_welcome", header(kServerId, 1), Welcome{3, WelcomeStatus::kOk});
  failed += write(dir, "02_welcome_full", header(kServerId, 2), Welcome{0, WelcomeStatus::kFull});

  Assign assign;
  assign.experiment = 1;
  assign.agent = Name("a2");
  assign.leader_is_robot = 1;
  assign.leader_id = 1;
  assign.leader_name = Name("a1");
  assign.lx_off = 0.5;
  assign.ly_off = -0.5;
  assign.ly_comp = 2;
  assign.ly_derivatives = 1;
  assign.Ke = 4;
  assign.Kz = 4;
  assign.L = 0.1;
  assign.control_rate = 100;
  assign.report_rate = 50;
  assign.hold_timeout = 0.25;
  assign.stop_timeout = 1;
  assign.has_sim = 1;
  assign.sim_params = kAgent1;
  assign.start_x = -1;
  assign.start_y = 0.5;
  assign.start_theta = 1.5707963267948966;
  assign.has_odometry = 1;
  assign.ticks_per_rev = 2048;
  assign.zeta = 1e-5;
  assign.noise = 1e-4;
  assign.seed = 42;
  assign.fix_every = 100;
  failed += write(dir, "03_assign", header(kServerId, 3), assign);
  assign.agent = Name(std::string(kNameMax, 'x'));
  assign.leader_name = Name(std::string(kNameMax, 'y'));
  failed += write(dir, "03_assign_longest_names", header(kServerId, 4), assign);

  failed += write(dir, "04_start", header(kServerId, 5), Start{1, 9'876'543'210, 10.0});
  failed += write(dir, "05_stop", header(kServerId, 6), Stop{1});
  failed += write(dir, "06_estop", header(kServerId, 7), Estop{});
  failed += write(dir, "07_ack", header(3, 8), Ack{MsgType::kAssign, 3, AckStatus::kOk});
  failed +=
      write(dir, "07_ack_refused", header(3, 9), Ack{MsgType::kStart, 5, AckStatus::kRefused});

  Reference ref;
  ref.experiment = 1;
  ref.t = 2.5;
  ref.p = {0.3, 1.2};
  ref.dp = {-0.1, 0.2};
  ref.ddp = {-0.04, -0.02};
  ref.d3p = {0.008, -0.016};
  ref.vd = 0.2236;
  ref.omegad = 0.2;
  failed += write(dir, "08_reference", header(kServerId, 10), ref);

  LeaderState leader;
  leader.experiment = 1;
  leader.leader_id = 1;
  leader.source_seq = 77;
  leader.t = 2.5;
  leader.x = 0.3;
  leader.y = 1.2;
  leader.theta = 2.0;
  leader.v = 0.22;
  leader.omega = 0.2;
  failed += write(dir, "09_leader_state", header(kServerId, 11), leader);

  State state;
  state.experiment = 1;
  state.t = 2.5;
  state.mode = Mode::kRunning;
  state.x = 0.31;
  state.y = 1.19;
  state.theta = 2.01;
  state.has_true_pose = 1;
  state.true_x = 0.31;
  state.true_y = 1.19;
  state.true_theta = 2.01;
  state.v = 0.22;
  state.omega = 0.2;
  state.ex = 0.01;
  state.ey = -0.01;
  state.u1 = 1.5;
  state.u2 = 0.1;
  state.tau_r = 0.2;
  state.tau_l = 0.15;
  state.input_seq = 10;
  state.input_arrival_ns = 1'234'000'000'000;
  state.input_age = 0.004;
  state.ticks = 250;
  state.exec_time_max_us = 12.5;
  state.rtt_ns = 80'000;
  state.clock_offset_ns = -5'000;
  failed += write(dir, "10_state", header(3, 12), state);
  state.mode = Mode::kStopped;
  state.stop_reason = StopReason::kTimeout;
  failed += write(dir, "10_state_stopped", header(3, 13), state);

  failed += write(dir, "11_ping", header(3, 14), Ping{7});
  failed +=
      write(dir, "12_pong", header(kServerId, 15), Pong{7, 1'234'567'890'123, 1'234'567'990'123});
  failed += write(dir, "13_estop_report", header(kServerId, 16), EstopReport{7, 4, 3, 1});
  return failed == 0 ? 0 : 1;
}
