// Tests server/leader_policy.*: the follower law that replaces a lost robot leader by the
// reference, with the offsets of the leader chain composed.
#include "server/leader_policy.h"

#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

namespace testbed::server {
namespace {

using control::LyCompMode;

scenario::Scenario pentagon() {
  std::ifstream f(std::string(TESTBED_SOURCE_DIR) + "/scenarios/circle_pentagon.json");
  return scenario::parse_scenario(nlohmann::json::parse(f), "circle_pentagon.json");
}

TEST(ComposedFollower, AFollowerOfTheReferenceKeepsItsOwnLaw) {
  const scenario::Scenario sc = pentagon();
  const control::FollowerConfig f = composed_follower(sc, 0);  // a1
  EXPECT_EQ(f.lx_off, 0.5);
  EXPECT_EQ(f.ly_off, 0.8);
  EXPECT_EQ(f.ly_comp, LyCompMode::kSmooth);
}

TEST(ComposedFollower, OffsetsAddAlongTheChainWithEachLinksL) {
  const scenario::Scenario sc = pentagon();
  // a3 follows a1 at (0.5, −0.4), a1 the reference at (0.5, 0.8), both with L = 0.05:
  // LX = 0.55 + 0.55 = 1.1, so Lxoff = 1.05; Lyoff = 0.4.
  const control::FollowerConfig f = composed_follower(sc, 2);
  EXPECT_NEAR(f.lx_off, 1.05, 1e-12);
  EXPECT_NEAR(f.ly_off, 0.4, 1e-12);
  // smooth is not valid for Lxoff 1.05 (its fit holds for 0 < Lxoff < 0.9): exact instead.
  EXPECT_EQ(f.ly_comp, LyCompMode::kExact);
  EXPECT_FALSE(f.ly_derivatives);
  EXPECT_EQ(f.gains.Ke, 1.5);
  EXPECT_NO_THROW(f.validate());
  const control::FollowerConfig g = composed_follower(sc, 3);  // a4 → a2: 0.4 − 0.8
  EXPECT_NEAR(g.lx_off, 1.05, 1e-12);
  EXPECT_NEAR(g.ly_off, -0.4, 1e-12);
}

TEST(ComposedFollower, ALongerChainAndItsOwnGainsAndCompensation) {
  nlohmann::json j = {{"name", "chain"},
                      {"duration", 10},
                      {"reference", {{"type", "line"}, {"speed", 0.5}, {"start", {0, 0, 0}}}},
                      {"agents",
                       {{{"id", "c"},
                         {"robot", "agent1"},
                         {"leader", "b"},
                         {"start", {-3, 0, 0}},
                         {"offset", {0.1, 0.1}},
                         {"gains", {{"L", 0.1}, {"Kz", 12}}},
                         {"ly_comp", "smooth"},
                         {"ly_derivatives", true}},
                        {{"id", "b"},
                         {"robot", "agent1"},
                         {"leader", "a"},
                         {"start", {-2, 0, 0}},
                         {"offset", {0.2, -0.3}}},
                        {{"id", "a"},
                         {"robot", "agent1"},
                         {"leader", "reference"},
                         {"start", {-1, 0, 0}},
                         {"offset", {0.3, 0.5}}}}}};
  const scenario::Scenario sc = scenario::parse_scenario(j, "chain.json");
  const control::FollowerConfig f = composed_follower(sc, 0);
  // LX = (0.1 + 0.1) + (0.05 + 0.2) + (0.05 + 0.3) = 0.8; with c's own L = 0.1: Lxoff 0.7.
  EXPECT_NEAR(f.lx_off, 0.7, 1e-12);
  EXPECT_NEAR(f.ly_off, 0.3, 1e-12);
  EXPECT_EQ(f.ly_comp, LyCompMode::kSmooth);  // 0.7 is inside the fit: c's own choice stays
  EXPECT_TRUE(f.ly_derivatives);
  EXPECT_EQ(f.gains.L, 0.1);
  EXPECT_EQ(f.gains.Kz, 12);
  EXPECT_NO_THROW(f.validate());
}

}  // namespace
}  // namespace testbed::server
