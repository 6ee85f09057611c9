// Private helpers shared by the kinematics sources.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <limits>

namespace hp6glue::detail {

/// Angle wrapped to (-pi, pi].
inline double wrap_pi(double a) {
  // Fast paths: IK angles are atan2 results plus at most one half turn (std::remainder costs ~14 ns).
  if (a > -M_PI && a <= M_PI) return a;
  if (a > M_PI && a <= 3 * M_PI) return a - 2 * M_PI;
  if (a <= -M_PI && a > -3 * M_PI) return a + 2 * M_PI;
  double w = std::remainder(a, 2 * M_PI);
  if (w <= -M_PI) w += 2 * M_PI;
  return w;
}

/// atan2(y, x) within ~2 ulp of std::atan2 (same quadrants, signed zeros and +-pi), about 3x faster than
/// glibc's (the closed-form IK spends most of its time in atan2). Branch-free apart from the fallback:
/// the octant reduction picks numerator and denominator, then Cephes' atan, x + x^3 P(x^2) / Q(x^2) on
/// |x| <= 0.66 (relative error 2.6e-18, the published minimax coefficients), with atan(t) = pi/4 +
/// atan((t - 1) / (t + 1)) on (0.66, 1]. The result is k pi/4 +- atan(u), k pi/4 split into hi + lo parts.
/// Zeros, infinities and NaNs go to std::atan2 (its conventions).
inline double atan2_fast(double y, double x) {
  const double ax = std::fabs(x), ay = std::fabs(y), sum = ax + ay;
  if (!(sum > 0 && sum < std::numeric_limits<double>::infinity())) return std::atan2(y, x);
  // Selects written as arithmetic so that the compiler emits no data-dependent branches.
  const double lo = std::min(ax, ay), hi = std::max(ax, ay);
  const int swap = ay > ax;        // angle above pi/4: atan(ax / ay) from pi/2
  const int mid = lo > 0.66 * hi;  // ratio in (0.66, 1]: shift by pi/4
  const double shift = mid * hi, low = mid * lo;
  const double t = (lo - shift) / (hi + low);
  const double z = t * t;
  const double p =
      ((((-8.750608600031904122785e-1 * z - 1.615753718733365076637e1) * z - 7.500855792314704667340e1) * z -
        1.228866684490136173410e2) *
           z -
       6.485021904942025371773e1) *
      z;
  const double q =
      ((((z + 2.485846490142306297962e1) * z + 1.650270098316988542046e2) * z + 4.328810604912902668951e2) * z +
       4.853903996359136964868e2) *
          z +
      1.945506571482613964425e2;
  const double r = t + t * (p / q);
  // angle = k pi/4 + s r: k = mid, after the swap pi/2 - (.), for x < 0 pi - (.).
  const int neg = x < 0;
  const int k1 = 2 * swap + mid * (1 - 2 * swap);
  const int k = 4 * neg + k1 * (1 - 2 * neg);
  const double s = (1 - 2 * swap) * (1 - 2 * neg);
  static constexpr double kHi[5] = {0.0, 0.7853981633974483, 1.5707963267948966, 2.356194490192345, 3.141592653589793};
  static constexpr double kLo[5] = {0.0, 3.061616997868383e-17, 6.123233995736766e-17, 9.184850993605148e-17,
                                    1.2246467991473532e-16};
  return std::copysign(kHi[k] + (kLo[k] + s * r), y);
}

inline Eigen::Isometry3d load_pose(const double* m) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = m[4 * r + c];
  return T;
}

}  // namespace hp6glue::detail
