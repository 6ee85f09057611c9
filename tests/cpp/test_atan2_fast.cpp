// The closed-form IK's atan2 replacement (cpp/src/kinematics_detail.hpp) against std::atan2: within
// 2 ulp everywhere, and the same results for zeros, signed zeros, infinities and NaN.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "../../cpp/src/kinematics_detail.hpp"

using hp6glue::detail::atan2_fast;

namespace {

double ulps(double expected, double got) {
  const double a = std::abs(expected);
  const double ulp = std::nextafter(a, std::numeric_limits<double>::infinity()) - a;
  return std::abs(expected - got) / ulp;
}

}  // namespace

TEST(Atan2Fast, WithinTwoUlpOfTheLibrary) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1), e(-300, 300);
  double worst = 0;
  for (int i = 0; i < 2000000; ++i) {
    double y = u(rng), x = u(rng);
    // Cases 1-4: near the x axis, near the y axis, near the diagonals, over the whole exponent range.
    if (i % 5 == 1) y *= 1e-9;
    if (i % 5 == 2) x *= 1e-12;
    if (i % 5 == 3) y = std::copysign(std::abs(x), y) * (1 + 1e-9 * u(rng));
    if (i % 5 == 4) {
      y = std::ldexp(y, static_cast<int>(e(rng)));
      x = std::ldexp(x, static_cast<int>(e(rng)));
    }
    const double want = std::atan2(y, x), got = atan2_fast(y, x);
    if (want != 0) worst = std::max(worst, ulps(want, got));
    ASSERT_EQ(std::signbit(want), std::signbit(got)) << y << ", " << x;
  }
  EXPECT_LE(worst, 2.0);
}

TEST(Atan2Fast, OctantBoundariesAndSpecialValues) {
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  const double v[] = {0.0, -0.0, 1.0, -1.0, 0.66, -0.66, 1e-310, -1e-310, 1e300, -1e300, inf, -inf, nan};
  for (double y : v)
    for (double x : v) {
      const double want = std::atan2(y, x), got = atan2_fast(y, x);
      if (std::isnan(want)) {
        EXPECT_TRUE(std::isnan(got)) << y << ", " << x;
        continue;
      }
      EXPECT_LE(ulps(want, got), 2.0) << y << ", " << x;
      EXPECT_EQ(std::signbit(want), std::signbit(got)) << y << ", " << x;
    }
  EXPECT_EQ(atan2_fast(0.0, -1.0), M_PI);
  EXPECT_EQ(atan2_fast(-0.0, -1.0), -M_PI);
  EXPECT_EQ(atan2_fast(1.0, 0.0), M_PI / 2);
  EXPECT_EQ(atan2_fast(1.0, 1.0), M_PI / 4);
}
