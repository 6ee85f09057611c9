// Private helpers shared by the kinematics sources.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "hp6glue/kinematics.hpp"

namespace hp6glue::detail {

/// Constants of one call: the arm (ArmGeometry), the folded tool, limits and turn joints.
struct IkLaneConsts {
  double shx, shz, upper_len, fore_len, alpha_u, psi, cos_psi, sin_psi;
  double sign[6];
  double M[3][3];  ///< R_tip_tool^-1 R_tip(0)^T: R06 = R_target M
  double v[3];     ///< c = p_target + R_target v (wrist centre)
  double lower[6], upper[6];
  int n_turns, turn_joint[8];
};

/// One pose per "lane": the operations the lane code (ik_hp6_lanes-inl.h) needs, on plain doubles, with
/// min / max as x86's minpd / maxpd (a < b ? a : b) so that this and the SIMD lanes agree bit for bit.
struct ScalarOps {
  using V = double;
  using M = bool;
  static constexpr std::size_t kLanes = 1;
  static double set(double x) { return x; }
  static double load(const double* p) { return *p; }
  static void store(double v, double* p) { *p = v; }
  static double sqrt(double x) { return std::sqrt(x); }
  static double abs(double x) { return std::fabs(x); }
  static double min(double a, double b) { return a < b ? a : b; }
  static double max(double a, double b) { return a > b ? a : b; }
  static double copysign(double m, double s) { return std::copysign(m, s); }
  static double neg(double x) { return -x; }
  static double sel(bool m, double a, double b) { return m ? a : b; }
  static bool lt(double a, double b) { return a < b; }
  static bool gt(double a, double b) { return a > b; }
  static bool le(double a, double b) { return a <= b; }
  static bool and_(bool a, bool b) { return a && b; }
  static bool or_(bool a, bool b) { return a || b; }
  static bool xor_(bool a, bool b) { return a != b; }
  static bool all(bool m) { return m; }
  template <class F>
  static double lanewise(bool ok, double r, double a, double b, F f) {
    return ok ? r : f(a, b);
  }
};

namespace scalar {
#include "ik_hp6_lanes-inl.h"
}  // namespace scalar

/// The 8 principal branch solutions of one pose, as ik_branches gives them.
struct IkBranchSet {
  bool exists[8];
  double q[8][6];
  double sing[8][3];  ///< (wrist rad, shoulder m, elbow rad)
};

/// Lane inputs of one tip pose: columns 0 and 1 of R06 (in[0..2], in[3..5]) and the wrist centre (in[6..8]).
inline void branch_inputs(const ArmGeometry& g, const Eigen::Isometry3d& T, double in[9]) {
  const Eigen::Matrix3d R06 = T.linear() * g.tip_rot_t;
  const Eigen::Vector3d c = T.translation() - R06 * g.tip_from_wrist;
  for (int r = 0; r < 3; ++r) {
    in[r] = R06(r, 0);
    in[3 + r] = R06(r, 1);
    in[6 + r] = c(r);
  }
}

/// ik_branches of n poses at once: SIMD lanes where the CPU has them (the same results bit for bit),
/// else the scalar lanes. Used by the path IK, which solves neighbouring poses together.
void ik_branches_many(const ArmGeometry& g, const Eigen::Isometry3d* T, std::size_t n, IkBranchSet* out);

/// Angle wrapped to (-pi, pi] (IK angles are atan2 results plus at most one half turn: fast paths, then
/// std::remainder, which costs ~14 ns).
inline double wrap_pi(double a) { return scalar::lanes_wrap_pi<ScalarOps>(a); }

/// The geometry part of IkLaneConsts.
inline void set_arm_consts(const ArmGeometry& g, IkLaneConsts& k) {
  k.shx = g.shoulder.x();
  k.shz = g.shoulder.y();
  k.upper_len = g.upper_len;
  k.fore_len = g.fore_len;
  k.alpha_u = g.alpha_u;
  k.psi = g.psi;
  k.cos_psi = g.cos_psi;
  k.sin_psi = g.sin_psi;
  for (int i = 0; i < 6; ++i) k.sign[i] = g.sign[i];
}

/// atan2(y, x) within ~2 ulp of std::atan2 (same quadrants, signed zeros and +-pi), about 3x faster than
/// glibc's (the closed-form IK spends most of its time in atan2). Branch-free apart from the fallback:
/// the octant reduction picks numerator and denominator, then Cephes' atan, x + x^3 P(x^2) / Q(x^2) on
/// |x| <= 0.66 (relative error 2.6e-18, the published minimax coefficients), with atan(t) = pi/4 +
/// atan((t - 1) / (t + 1)) on (0.66, 1]. The result is k pi/4 +- atan(u), k pi/4 split into hi + lo parts.
/// Zeros, infinities and NaNs go to std::atan2 (its conventions).
inline double atan2_fast(double y, double x) { return scalar::lanes_atan2<ScalarOps>(y, x); }

inline Eigen::Isometry3d load_pose(const double* m) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = m[4 * r + c];
  return T;
}

}  // namespace hp6glue::detail
