// Private helpers shared by the kinematics sources.
#pragma once

#include <Eigen/Geometry>
#include <cmath>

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

inline Eigen::Isometry3d load_pose(const double* m) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = m[4 * r + c];
  return T;
}

}  // namespace hp6glue::detail
