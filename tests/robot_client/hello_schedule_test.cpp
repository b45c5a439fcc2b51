// Tests robot_client/hello_schedule.*: a daemon refused by the server (issue 12 item 15:
// "name in use" logged 10 lines a second, forever) backs off exponentially to 5 s between
// HELLOs, keeps trying, logs the first refusal and then one summary every 30 s; welcomed,
// it says HELLO at its cadence again. Simulated time: ticks of the daemon's 100 ms timer.
#include "robot_client/hello_schedule.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

namespace testbed::robot {
namespace {

constexpr std::int64_t kTick = 100'000'000;  // the daemon's timer [ns]
constexpr std::int64_t kT0 = 5'000'000'000;

struct Trace {
  std::vector<std::int64_t> hellos;  // when a HELLO went out [ns]
  std::vector<std::string> lines;    // what was logged
};

// `seconds` of ticks from `from`, the server refusing every HELLO at once.
Trace refused_for(HelloSchedule& s, std::int64_t from, double seconds) {
  Trace r;
  for (std::int64_t t = from; t < from + static_cast<std::int64_t>(seconds * 1e9); t += kTick) {
    if (!s.due(t)) continue;
    s.sent(t, kTick);
    r.hellos.push_back(t);
    if (auto line = s.refused(protocol::WelcomeStatus::kNameInUse, t)) r.lines.push_back(*line);
  }
  return r;
}

TEST(HelloSchedule, UntilAnAnswerEveryTick) {
  HelloSchedule s;
  int n = 0;
  for (std::int64_t t = kT0; t < kT0 + 10 * kTick; t += kTick)
    if (s.due(t)) s.sent(t, kTick), ++n;
  EXPECT_EQ(n, 10);
  EXPECT_EQ(s.backoff_ns(), 0);
}

TEST(HelloSchedule, RefusedItBacksOffExponentiallyToFiveSecondsAndKeepsTrying) {
  HelloSchedule s;
  const Trace r = refused_for(s, kT0, 60);
  ASSERT_GE(r.hellos.size(), 2u);
  std::vector<std::int64_t> gaps;
  for (std::size_t i = 1; i < r.hellos.size(); ++i) gaps.push_back(r.hellos[i] - r.hellos[i - 1]);
  // 0.2, 0.4, 0.8, 1.6, 3.2 s, then 5 s on end (to the 100 ms tick).
  const std::vector<std::int64_t> first = {2 * kTick, 4 * kTick, 8 * kTick, 16 * kTick, 32 * kTick};
  for (std::size_t i = 0; i < first.size(); ++i) EXPECT_EQ(gaps[i], first[i]) << i;
  for (std::size_t i = first.size(); i < gaps.size(); ++i) EXPECT_EQ(gaps[i], 50 * kTick) << i;
  // 60 s: 6.2 s of doubling, then one every 5 s (before: 600 HELLOs, 600 lines).
  EXPECT_EQ(r.hellos.size(), 16u);
  EXPECT_EQ(s.refusals(), 16u);
  EXPECT_EQ(s.backoff_ns(), HelloSchedule::kMaxBackoffNs);
}

TEST(HelloSchedule, SaysItOnceThenASummaryEveryThirtySeconds) {
  HelloSchedule s;
  const Trace r = refused_for(s, kT0, 95);
  ASSERT_EQ(r.lines.size(), 4u);  // at 0, then at the first refusal ≥ 30, 60, 90 s after
  EXPECT_EQ(r.lines[0].rfind("refused: name in use", 0), 0u) << r.lines[0];
  for (std::size_t i = 1; i < r.lines.size(); ++i)
    EXPECT_EQ(r.lines[i].rfind("still refused: name in use (", 0), 0u) << r.lines[i];
  EXPECT_NE(r.lines[1].find("refusals in the last 30.0 s"), std::string::npos) << r.lines[1];
}

TEST(HelloSchedule, WelcomedItSaysHowLongAndGoesBackToItsCadence) {
  HelloSchedule s;
  const Trace r = refused_for(s, kT0, 10);
  const std::int64_t t = kT0 + 10'000'000'000;
  const auto line = s.welcomed(t);
  ASSERT_TRUE(line.has_value());
  EXPECT_NE(line->find("taken after " + std::to_string(r.hellos.size()) + " refusals"),
            std::string::npos)
      << *line;
  EXPECT_EQ(s.backoff_ns(), 0);
  EXPECT_TRUE(s.due(t));
  s.sent(t, kTick);
  EXPECT_FALSE(s.due(t + kTick - 1));
  EXPECT_TRUE(s.due(t + kTick));
  EXPECT_FALSE(s.welcomed(t + kTick).has_value());  // nothing to say without refusals
  // A new refusal later is said again, once, and the back-off starts from the beginning.
  const Trace again = refused_for(s, t + 100 * kTick, 3);
  ASSERT_EQ(again.lines.size(), 1u);
  EXPECT_EQ(again.lines[0].rfind("refused: ", 0), 0u);
  ASSERT_GE(again.hellos.size(), 2u);
  EXPECT_EQ(again.hellos[1] - again.hellos[0], 2 * kTick);
}

TEST(HelloSchedule, AServerSilenceCadenceIsKeptWithoutRefusals) {
  HelloSchedule s;
  s.sent(kT0, 5 * kTick);  // the daemon's 0.5 s while the server is silent
  EXPECT_FALSE(s.due(kT0 + 4 * kTick));
  EXPECT_TRUE(s.due(kT0 + 5 * kTick));
}

}  // namespace
}  // namespace testbed::robot
