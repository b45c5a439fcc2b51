// Tests of control/ly_comp.*: curvature compensation (spec eq. 5–6).
#include "control/ly_comp.h"

#include <gtest/gtest.h>

#include <cmath>

namespace testbed::control {
namespace {

TEST(LyComp, ExactMatchesDefinition) {
  const double lambda = 0.5;
  EXPECT_EQ(ly_comp_exact(0, true, lambda).value, 0.0);  // ωd = 0
  EXPECT_NEAR(ly_comp_exact(5, false, lambda).value, 5 - std::sqrt(25 - 0.25), 1e-15);
  EXPECT_NEAR(ly_comp_exact(-5, false, lambda).value, -(5 - std::sqrt(25 - 0.25)), 1e-15);
  EXPECT_EQ(ly_comp_exact(0.3, false, lambda).value, 0.3);  // |Rc| < λ: Rc
  EXPECT_EQ(ly_comp_exact(0.5, false, lambda).value, 0.5);  // peak at |Rc| = λ
  EXPECT_EQ(ly_comp_exact(7, false, 0.0).value, 0.0);       // λ = 0: no compensation
}

TEST(LyComp, SmoothPeakIsAbout047AgainstExact05) {
  const double s = ly_comp_smooth(0.5, false, 0.5).value;
  EXPECT_NEAR(s, 0.47, 0.005);  // spec: ≈0.47 against 0.5 at Rc = λ = 0.5
  EXPECT_EQ(ly_comp_exact(0.5, false, 0.5).value, 0.5);
  // Odd in Rc, and zero for a straight leader.
  EXPECT_NEAR(ly_comp_smooth(-0.5, false, 0.5).value, -s, 1e-15);
  EXPECT_EQ(ly_comp_smooth(0, true, 0.5).value, 0.0);
  EXPECT_NEAR(ly_comp_smooth(1e9, false, 0.5).value, 0.0, 1e-8);
}

TEST(LyComp, SmoothPeakTracksTheExactPeak) {
  // The exact law peaks at LYcomp = λ for Rc = λ; the authors' fit peaks within 15 %.
  for (double lambda : {0.2, 0.3, 0.5, 0.7, 0.8}) {
    double peak = 0;
    for (double rc = 0; rc <= 3 * lambda; rc += 1e-3 * lambda)
      peak = std::max(peak, ly_comp_smooth(rc, false, lambda).value);
    EXPECT_NEAR(peak, lambda, 0.15 * lambda) << "lambda " << lambda;
  }
}

TEST(LyComp, SmoothUnderCompensatesFarFromThePeak) {
  // Finding (docs/control.md): the fit is a second difference of atan, so it decays
  // like 1/Rc³ where the exact law decays like λ²/(2 Rc). On the paper's circle
  // (Rc = 5 m, λ = 0.5 m) it compensates 1 mm of the exact law's 25 mm.
  for (double lambda : {0.2, 0.5, 0.8}) {
    for (double rc = 6 * lambda; rc < 50; rc *= 1.1) {
      const double s = ly_comp_smooth(rc, false, lambda).value;
      const double e = ly_comp_exact(rc, false, lambda).value;
      EXPECT_GE(s, 0) << rc;
      EXPECT_LT(s, e) << rc;
    }
  }
  EXPECT_NEAR(ly_comp_exact(5, false, 0.5).value, 0.0251, 1e-4);
  EXPECT_NEAR(ly_comp_smooth(5, false, 0.5).value, 0.0010, 1e-4);
}

TEST(LyComp, DerivativesMatchFiniteDifferences) {
  const double h = 1e-6;
  for (double lambda : {0.3, 0.5}) {
    for (double rc : {-4.0, -0.9, -0.2, 0.1, 0.45, 0.7, 2.0, 8.0}) {
      const auto c = ly_comp_smooth(rc, false, lambda);
      const auto p = ly_comp_smooth(rc + h, false, lambda),
                 m = ly_comp_smooth(rc - h, false, lambda);
      EXPECT_NEAR(c.d1, (p.value - m.value) / (2 * h), 1e-6);
      EXPECT_NEAR(c.d2, (p.d1 - m.d1) / (2 * h), 1e-5);
      if (std::abs(std::abs(rc) - lambda) > 0.1) {
        const auto ce = ly_comp_exact(rc, false, lambda);
        const auto pe = ly_comp_exact(rc + h, false, lambda),
                   me = ly_comp_exact(rc - h, false, lambda);
        EXPECT_NEAR(ce.d1, (pe.value - me.value) / (2 * h), 1e-6);
        EXPECT_NEAR(ce.d2, (pe.d1 - me.d1) / (2 * h), 1e-4);
      }
    }
  }
}

TEST(LyComp, ModeNames) {
  LyCompMode m{};
  ASSERT_TRUE(parse_ly_comp_mode("smooth", m));
  EXPECT_EQ(m, LyCompMode::kSmooth);
  ASSERT_TRUE(parse_ly_comp_mode("exact", m));
  EXPECT_STREQ(to_string(m), "exact");
  EXPECT_FALSE(parse_ly_comp_mode("Smooth", m));
  EXPECT_TRUE(smooth_lambda_valid(0.5));
  EXPECT_FALSE(smooth_lambda_valid(0.0));
  EXPECT_FALSE(smooth_lambda_valid(0.9));
}

}  // namespace
}  // namespace testbed::control
