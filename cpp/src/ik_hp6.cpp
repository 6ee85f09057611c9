// Closed-form IK of a ROS-I Yaskawa-layout 6R arm with a spherical wrist (the HP6), all 8 branches plus
// the +-360 deg turn alternatives. Derivation (docs/kinematics.md), with theta_i = sign_i * q_i:
//   T(q) = Trans(c) * R * Trans(-w0) * T_tip(0),  R = Rz(t1) Ry(t2 + t3) Rx(t4) Ry(t5) Rx(t6),
//   c = Rz(t1) (S + Ry(t2) (U + Ry(t3) V))   (S shoulder, U upper arm, V forearm in the x-z plane).
// Position: t1 from the wrist centre's azimuth (front, or rear = +pi); in the arm plane the elbow
// angle gamma = t2' - beta satisfies sin(gamma) = (D^2 - |U|^2 - |V|^2) / (2 |U| |V|), so
// t3 = psi + alpha_u - gamma and t2' = atan2(A x - B z, B x + A z) with A = |U| + |V| sin(gamma),
// B = |V| cos(gamma). Orientation: Rx(t4) Ry(t5) Rx(t6) = (Rz(t1) Ry(t2 + t3))^T R_target R_tip(0)^T,
// an X-Y-X Euler decomposition with two solutions (t4, t5, t6) and (t4 + pi, -t5, t6 + pi).
#include <cmath>
#include <limits>

#include "hp6glue/kinematics.hpp"
#include "kinematics_detail.hpp"

namespace hp6glue {

using detail::atan2_fast;
using detail::wrap_pi;

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kSingularEps = 1e-12;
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
  const Eigen::Matrix3d R06 = T.linear() * g.tip_rot_t;
  const Eigen::Vector3d c = T.translation() - R06 * g.tip_from_wrist;
  const double A2 = g.upper_len, L = g.fore_len, alpha_u = g.alpha_u, psi = g.psi;
  const double rho = std::sqrt(c.x() * c.x() + c.y() * c.y());
  const double cpsi = g.cos_psi, spsi = g.sin_psi;
  double c1 = 1, s1 = 0;
  if (rho > kSingularEps) {
    c1 = c.x() / rho;
    s1 = c.y() / rho;
  }
  const double t1f = atan2_fast(s1, c1);
  int count = 0;
  for (int sh = 0; sh < 2; ++sh) {
    const double ct1 = sh ? -c1 : c1, st1 = sh ? -s1 : s1;
    const double t1 = sh ? t1f + M_PI : t1f;
    const double x = (sh ? -rho : rho) - g.shoulder.x(), z = c.z() - g.shoulder.y();
    const double D2 = x * x + z * z;
    double s = (D2 - A2 * A2 - L * L) / (2 * A2 * L);
    const bool reach = D2 > 0 && std::abs(s) <= 1 + 1e-12;
    s = std::clamp(s, -1.0, 1.0);
    const double cg_abs = std::sqrt(std::max(0.0, 1 - s * s));
    const double g1 = atan2_fast(s, cg_abs);  // asin(s), consistent with the (s, cg) pair used for t2
    const double elbow_dist = M_PI / 2 - std::abs(g1);
    // Rz(t1)^T R06, columns 0 and 1 only (the X-Y-X decomposition below never reads column 2).
    const double P00 = ct1 * R06(0, 0) + st1 * R06(1, 0), P01 = ct1 * R06(0, 1) + st1 * R06(1, 1);
    const double P10 = ct1 * R06(1, 0) - st1 * R06(0, 0), P11 = ct1 * R06(1, 1) - st1 * R06(0, 1);
    const double P20 = R06(2, 0), P21 = R06(2, 1);
    for (int el = 0; el < 2; ++el) {
      const int b0 = 4 * sh + 2 * el;
      if (!reach) {
        for (int w = 0; w < 2; ++w) {
          exists[b0 + w] = false;
          for (int i = 0; i < 6; ++i) q[b0 + w][i] = kNaN;
          sing[b0 + w][0] = sing[b0 + w][1] = sing[b0 + w][2] = kNaN;
        }
        continue;
      }
      const double sg = s, cg = el ? -cg_abs : cg_abs;
      const double gamma = el ? M_PI - g1 : g1;
      const double A = A2 + L * sg, B = L * cg;
      const double ys = A * x - B * z, xs = B * x + A * z;
      const double t2p = atan2_fast(ys, xs);
      const double t2 = t2p - alpha_u;
      const double t3 = psi + alpha_u - gamma;
      // cos / sin of phi = t2 + t3 = t2p - gamma + psi, without trigonometric calls.
      const double nrm = std::sqrt(xs * xs + ys * ys);
      const double c2p = nrm > 0 ? xs / nrm : 1.0, s2p = nrm > 0 ? ys / nrm : 0.0;
      const double cb = c2p * cg + s2p * sg, sbeta = s2p * cg - c2p * sg;
      const double cp = cb * cpsi - sbeta * spsi, sp = sbeta * cpsi + cb * spsi;
      // M = Ry(phi)^T P, columns 0 and 1 (row 1 of M is row 1 of P)
      const double M00 = cp * P00 - sp * P20, M01 = cp * P01 - sp * P21;
      const double M10 = P10, M11 = P11;
      const double M20 = sp * P00 + cp * P20, M21 = sp * P01 + cp * P21;
      const double sb = std::sqrt(M10 * M10 + M20 * M20);
      double a, bb, cc;
      if (sb > kSingularEps) {
        bb = atan2_fast(sb, M00);
        a = atan2_fast(M10, -M20);
        // t6 from Rx(t6) = Ry(-t5) Rx(-t4) M rather than atan2(M01, M02): near B = 0 those two entries are
        // O(sin B) and t4 + t6 would lose accuracy; the lower-right block stays O(1).
        const double ca = -M20 / sb, sa = M10 / sb, cbv = M00;
        const double n11 = ca * M11 + sa * M21;
        const double n21 = sb * M01 + cbv * (-sa * M11 + ca * M21);
        cc = atan2_fast(n21, n11);
      } else if (M00 > 0) {  // B = 0: only t4 + t6 is defined; put it all in t6
        bb = 0;
        a = 0;
        cc = atan2_fast(M21, M11);
      } else {  // B = pi
        bb = M_PI;
        a = 0;
        cc = -atan2_fast(M21, M11);
      }
      const double wrist_dist = std::min(std::abs(bb), M_PI - std::abs(bb));
      // The arm joints are shared by the two wrist solutions: wrap them once.
      const double q1 = g.sign[0] * wrap_pi(t1), q2 = g.sign[1] * wrap_pi(t2), q3 = g.sign[2] * wrap_pi(t3);
      const double th[2][3] = {{a, bb, cc}, {a + M_PI, -bb, cc + M_PI}};
      for (int w = 0; w < 2; ++w) {
        const int b = b0 + w;
        exists[b] = true;
        q[b][0] = q1;
        q[b][1] = q2;
        q[b][2] = q3;
        for (int i = 0; i < 3; ++i) q[b][3 + i] = g.sign[3 + i] * wrap_pi(th[w][i]);
        sing[b][0] = wrist_dist;
        sing[b][1] = rho;
        sing[b][2] = elbow_dist;
        ++count;
      }
    }
  }
  return count;
}

void ik_closed_form(const RobotModel& model, const ArmGeometry& g, const double* T, std::size_t n,
                    const double* T_tip_tool, bool turns, const IkOutput& out) {
  const auto& lim = model.limits();
  const std::vector<int> tj = turns ? turn_joints(model) : std::vector<int>{};
  const std::size_t A = std::size_t{1} << tj.size();
  const std::size_t K = 8 * A;
  const bool has_tool = T_tip_tool != nullptr;
  const Eigen::Isometry3d Ti = has_tool ? detail::load_pose(T_tip_tool).inverse() : Eigen::Isometry3d::Identity();
  // Local copies: stores into the output arrays could alias the model's limits as far as the compiler knows.
  double lower[6], upper[6];
  for (int i = 0; i < 6; ++i) lower[i] = lim[i].lower, upper[i] = lim[i].upper;
  const int n_turns = static_cast<int>(tj.size());
  int turn_joint[8] = {};
  for (int j = 0; j < n_turns && j < 8; ++j) turn_joint[j] = tj[j];
  const IkOutput o = out;
  double qb[8][6], sing[8][3];
  bool ex[8];
  for (std::size_t k = 0; k < n; ++k) {
    Eigen::Isometry3d target = detail::load_pose(T + 16 * k);
    if (has_tool) target = target * Ti;
    ik_branches(g, target, qb, ex, sing);
    bool any_exists = false, any_valid = false;
    for (int b = 0; b < 8; ++b) {
      const bool e = ex[b];
      any_exists = any_exists || e;
      for (std::size_t a = 0; a < A; ++a) {
        const std::size_t slot = k * K + b * A + a;
        double qs[6];
        for (int i = 0; i < 6; ++i) qs[i] = qb[b][i];
        if (e)
          for (int j = 0; j < n_turns; ++j)
            if (a >> j & 1) qs[turn_joint[j]] -= qs[turn_joint[j]] > 0 ? 2 * M_PI : -2 * M_PI;
        double margin = kNaN;
        bool valid = false;
        if (e) {
          margin = std::numeric_limits<double>::infinity();
          for (int i = 0; i < 6; ++i) margin = std::min(margin, std::min(qs[i] - lower[i], upper[i] - qs[i]));
          valid = margin >= -kLimitTolerance;
        }
        any_valid = any_valid || valid;
        if (o.q)
          for (int i = 0; i < 6; ++i) o.q[slot * 6 + i] = qs[i];
        if (o.exists) o.exists[slot] = e;
        if (o.valid) o.valid[slot] = valid;
        if (o.limit_margin) o.limit_margin[slot] = margin;
        if (o.wrist_sing) o.wrist_sing[slot] = sing[b][0];
        if (o.shoulder_sing) o.shoulder_sing[slot] = sing[b][1];
        if (o.elbow_sing) o.elbow_sing[slot] = sing[b][2];
        if (o.solver) o.solver[slot] = static_cast<std::uint8_t>(e ? IkSolver::ClosedForm : IkSolver::None);
      }
    }
    if (o.status)
      o.status[k] = static_cast<std::uint8_t>(any_valid    ? IkStatus::Ok
                                              : any_exists ? IkStatus::OutOfLimits
                                                           : IkStatus::Unreachable);
  }
}

}  // namespace hp6glue
