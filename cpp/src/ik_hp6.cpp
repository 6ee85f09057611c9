// Closed-form IK of a ROS-I Yaskawa-layout 6R arm with a spherical wrist (the HP6), all 8 branches plus
// the +-360 deg turn alternatives. Derivation (docs/kinematics.md), with theta_i = sign_i * q_i:
//   T(q) = Trans(c) * R * Trans(-w0) * T_tip(0),  R = Rz(t1) Ry(t2 + t3) Rx(t4) Ry(t5) Rx(t6),
//   c = Rz(t1) (S + Ry(t2) (U + Ry(t3) V))   (S shoulder, U upper arm, V forearm in the x-z plane).
// Position: t1 from the wrist centre's azimuth (front, or rear = +pi); in the arm plane the elbow
// angle gamma = t2' - beta satisfies sin(gamma) = (D^2 - |U|^2 - |V|^2) / (2 |U| |V|), so
// t3 = psi + alpha_u - gamma and t2' = atan2(A x - B z, B x + A z) with A = |U| + |V| sin(gamma),
// B = |V| cos(gamma). Orientation: Rx(t4) Ry(t5) Rx(t6) = (Rz(t1) Ry(t2 + t3))^T R_target R_tip(0)^T,
// an X-Y-X Euler decomposition with two solutions (t4, t5, t6) and (t4 + pi, -t5, t6 + pi).
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "hp6glue/kinematics.hpp"
#include "ik_hp6_simd.hpp"
#include "kinematics_detail.hpp"

namespace hp6glue {

namespace {

using detail::ScalarOps;

detail::IkLaneConsts lane_consts(const RobotModel& model, const ArmGeometry& g, const double* T_tip_tool, bool turns) {
  detail::IkLaneConsts k{};
  detail::set_arm_consts(g, k);
  // target = T inv(T_tip_tool): R06 = R_T (R_ti R_tip(0)^T), c = p_T + R_T (p_ti - R_ti R_tip(0)^T w).
  const Eigen::Isometry3d Ti = T_tip_tool ? detail::load_pose(T_tip_tool).inverse() : Eigen::Isometry3d::Identity();
  const Eigen::Matrix3d M = Ti.linear() * g.tip_rot_t;
  const Eigen::Vector3d v = Ti.translation() - M * g.tip_from_wrist;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) k.M[r][c] = M(r, c);
    k.v[r] = v(r);
  }
  for (std::size_t i = 0; i < 6 && i < model.dof(); ++i) {
    k.lower[i] = model.limits()[i].lower;
    k.upper[i] = model.limits()[i].upper;
  }
  const std::vector<int> tj = turns ? turn_joints(model) : std::vector<int>{};
  if (tj.size() > 4) throw std::invalid_argument("closed-form IK: more than 4 joints with a range over 360 deg");
  k.n_turns = static_cast<int>(tj.size());
  for (int j = 0; j < k.n_turns; ++j) k.turn_joint[j] = tj[j];
  return k;
}

}  // namespace

std::vector<int> turn_joints(const RobotModel& model) {
  std::vector<int> out;
  for (std::size_t i = 0; i < model.dof(); ++i) {
    const auto& l = model.limits()[i];
    if (l.upper - l.lower > 2 * M_PI + 1e-9) out.push_back(static_cast<int>(i));
  }
  return out;
}

std::vector<IkSlot> ik_slots(const RobotModel& model, bool turns) {
  const std::uint32_t A = turns ? (1u << turn_joints(model).size()) : 1u;
  std::vector<IkSlot> out;
  for (int b = 0; b < 8; ++b)
    for (std::uint32_t a = 0; a < A; ++a) out.push_back({b >> 2, (b >> 1) & 1, b & 1, a});
  return out;
}

int ik_branches(const ArmGeometry& g, const Eigen::Isometry3d& T, double q[8][6], bool exists[8], double sing[8][3]) {
  detail::IkLaneConsts k{};
  detail::set_arm_consts(g, k);
  double in[9];
  detail::branch_inputs(g, T, in);
  detail::scalar::IkLaneBranches<ScalarOps> br;
  detail::scalar::lanes_branches<ScalarOps>(k, in, in + 3, in + 6, br);
  int count = 0;
  for (int b = 0; b < 8; ++b) {
    exists[b] = br.exists[b];
    count += exists[b];
    for (int i = 0; i < 6; ++i) q[b][i] = br.q[b][i];
    for (int i = 0; i < 3; ++i) sing[b][i] = br.sing[b][i];
  }
  return count;
}

namespace detail {

void ik_branches_many(const ArmGeometry& g, const Eigen::Isometry3d* T, std::size_t n, IkBranchSet* out) {
  IkLaneConsts k{};
  set_arm_consts(g, k);
  constexpr std::size_t kGroup = 16;  // poses per SIMD call (whole AVX-512 and AVX2 registers)
  double in[9 * kGroup];
  for (std::size_t i = 0; i < n; i += kGroup) {
    const std::size_t m = std::min(kGroup, n - i);
    for (std::size_t p = 0; p < m; ++p) branch_inputs(g, T[i + p], in + 9 * p);
    if (ik_branches_simd(k, in, m, out + i)) continue;
    for (std::size_t p = 0; p < m; ++p) ik_branches(g, T[i + p], out[i + p].q, out[i + p].exists, out[i + p].sing);
  }
}

}  // namespace detail

void ik_closed_form(const RobotModel& model, const ArmGeometry& g, const double* T, std::size_t n,
                    const double* T_tip_tool, bool turns, const IkOutput& out, IkSimd simd) {
  const detail::IkLaneConsts k = lane_consts(model, g, T_tip_tool, turns);
  if (detail::ik_range_simd(simd, k, T, n, out)) return;
  if (simd != IkSimd::Best && simd != IkSimd::Scalar)
    throw std::invalid_argument(std::string("closed-form IK: ") + ik_simd_name(simd) + " is not available here");
  std::vector<double> scratch(detail::scalar::lanes_ik_scratch(std::size_t{8} << k.n_turns, 1));
  for (std::size_t i = 0; i < n; ++i) detail::scalar::lanes_ik<ScalarOps>(k, T, i, 1, out, scratch.data());
}

std::vector<IkSimd> ik_simd_available() {
  std::vector<IkSimd> out = detail::ik_simd_targets();
  out.push_back(IkSimd::Scalar);
  return out;
}

const char* ik_simd_name(IkSimd s) {
  switch (s) {
    case IkSimd::Best:
      return ik_simd_name(ik_simd_available().front());
    case IkSimd::Avx512:
      return "AVX-512";
    case IkSimd::Avx2:
      return "AVX2";
    case IkSimd::Scalar:
      return "scalar";
  }
  return "?";
}

}  // namespace hp6glue
