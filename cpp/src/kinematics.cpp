// Jacobian (KDL), numeric IK (KDL LMA / NR_JL), layout detection and RCONF flags. The closed-form IK
// is in ik_hp6.cpp, path IK in path_ik.cpp, pulses in pulses.cpp.
#include "hp6glue/kinematics.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl/chainiksolverpos_nr_jl.hpp>
#include <kdl/chainiksolvervel_pinv.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarray.hpp>
#include <limits>

#include "hp6glue/error.hpp"
#include "kdl_chain.hpp"
#include "kinematics_detail.hpp"

namespace hp6glue {

using detail::wrap_pi;

void jacobian_batch(const RobotModel& model, const double* q, std::size_t n, const std::string& frame, double* out) {
  const auto [link, offset] = model.frame_anchor(frame);
  const std::size_t dof = model.dof();
  const KDL::Chain& chain = model.kdl().chain;
  KDL::ChainJntToJacSolver solver(chain);
  KDL::JntArray jq(static_cast<unsigned>(dof));
  KDL::Jacobian J(static_cast<unsigned>(dof));
  for (std::size_t k = 0; k < n; ++k) {
    for (std::size_t i = 0; i < dof; ++i) jq(static_cast<unsigned>(i)) = q[k * dof + i];
    double* o = out + k * 6 * dof;
    if (link == 0) {
      std::fill(o, o + 6 * dof, 0.0);
      continue;
    }
    SetToZero(J);
    const int rc = solver.JntToJac(jq, J, static_cast<int>(link));
    if (rc < 0) throw Error("KDL ChainJntToJacSolver failed (code " + std::to_string(rc) + ")");
    if (!offset.translation().isZero(0)) {
      // Move the reference point from the link origin to the frame origin (base coordinates).
      const Eigen::Isometry3d T_link = model.link_poses(q + k * dof)[link];
      const Eigen::Vector3d d = T_link.linear() * offset.translation();
      J.changeRefPoint(KDL::Vector(d.x(), d.y(), d.z()));
    }
    for (int r = 0; r < 6; ++r)
      for (std::size_t c = 0; c < dof; ++c) o[r * dof + c] = J(r, static_cast<unsigned>(c));
  }
}

// ---- layout detection ----------------------------------------------------------------------------

std::optional<ArmGeometry> detect_arm_geometry(const RobotModel& m, double max_deviation, std::string* why) {
  auto fail = [&](const std::string& s) -> std::optional<ArmGeometry> {
    if (why) *why = s;
    return std::nullopt;
  };
  if (m.dof() != 6) return fail("the chain has " + std::to_string(m.dof()) + " joints, not 6");
  const double q0[6] = {0, 0, 0, 0, 0, 0};
  const auto poses = m.link_poses(q0);
  Eigen::Vector3d axis[6], org[6];
  for (std::size_t i = 0; i < m.chain_joints().size(); ++i) {
    const ChainJoint& j = m.chain_joints()[i];
    if (j.q_index < 0) continue;
    if (j.type == ChainJoint::Type::Prismatic) return fail("joint " + j.name + " is prismatic");
    const Eigen::Isometry3d F = poses[i] * j.origin;
    axis[j.q_index] = F.linear() * j.axis;
    org[j.q_index] = F.translation();
  }
  const Eigen::Vector3d X = Eigen::Vector3d::UnitX(), Y = Eigen::Vector3d::UnitY(), Z = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d canon[6] = {Z, Y, Y, X, Y, X};
  const char* names[6] = {"1 (S) about z", "2 (L) about y", "3 (U) about y",
                          "4 (R) about x", "5 (B) about y", "6 (T) about x"};
  ArmGeometry g;
  double dev = 0;
  for (int i = 0; i < 6; ++i) {
    const double d = axis[i].dot(canon[i]);
    if (std::abs(d) < 0.5) return fail(std::string("joint ") + names[i] + " is not the ROS-I Yaskawa layout");
    g.sign[i] = d > 0 ? 1.0 : -1.0;
    dev = std::max(dev, (axis[i] - g.sign[i] * canon[i]).norm());
  }
  dev = std::max({dev, std::abs(org[0].x()), std::abs(org[0].y())});  // S axis through the base origin
  const Eigen::Vector3d w(org[4].x(), org[3].y(), org[3].z());        // R axis meets the B axis
  dev = std::max(
      {dev, std::abs(org[4].z() - w.z()), std::abs(org[5].y() - w.y()), std::abs(org[5].z() - w.z()), std::abs(w.y())});
  if (dev > max_deviation)
    return fail("the joint axes depart from the spherical-wrist layout by " + std::to_string(dev));
  g.shoulder = {org[1].x(), org[1].z()};
  g.upper_arm = {org[2].x() - org[1].x(), org[2].z() - org[1].z()};
  g.forearm = {w.x() - org[2].x(), w.z() - org[2].z()};
  g.wrist_zero = w;
  g.tip_zero = m.fk(q0);
  g.deviation = dev;
  if (g.upper_arm.norm() < 1e-9 || g.forearm.norm() < 1e-9) return fail("zero-length arm link");
  g.update_derived();
  return g;
}

void ArmGeometry::update_derived() {
  upper_len = upper_arm.norm();
  fore_len = forearm.norm();
  alpha_u = std::atan2(upper_arm.x(), upper_arm.y());
  psi = std::atan2(forearm.y(), forearm.x());
  cos_psi = std::cos(psi);
  sin_psi = std::sin(psi);
  tip_rot_t = tip_zero.linear().transpose();
  tip_from_wrist = tip_zero.translation() - wrist_zero;
}

Eigen::Isometry3d arm_fk(const ArmGeometry& g, const double* q) {
  double th[6];
  for (int i = 0; i < 6; ++i) th[i] = g.sign[i] * q[i];
  using AA = Eigen::AngleAxisd;
  const Eigen::Matrix3d Rz1 = AA(th[0], Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Matrix3d Ry2 = AA(th[1], Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Matrix3d Ry3 = AA(th[2], Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d S(g.shoulder.x(), 0, g.shoulder.y()), U(g.upper_arm.x(), 0, g.upper_arm.y()),
      V(g.forearm.x(), 0, g.forearm.y());
  const Eigen::Vector3d c = Rz1 * (S + Ry2 * (U + Ry3 * V));
  const Eigen::Matrix3d R = Rz1 * Ry2 * Ry3 * AA(th[3], Eigen::Vector3d::UnitX()).toRotationMatrix() *
                            AA(th[4], Eigen::Vector3d::UnitY()).toRotationMatrix() *
                            AA(th[5], Eigen::Vector3d::UnitX()).toRotationMatrix();
  Eigen::Isometry3d E = Eigen::Isometry3d::Identity();
  E.linear() = R;
  E.translation() = c - R * g.wrist_zero;
  return E * g.tip_zero;
}

void singularity_distances(const ArmGeometry& g, const double* q, std::size_t n, double* out) {
  for (std::size_t k = 0; k < n; ++k) {
    const double* qk = q + 6 * k;
    const double t2 = g.sign[1] * qk[1], t3 = g.sign[2] * qk[2], t5 = wrap_pi(g.sign[4] * qk[4]);
    const double t23 = t2 + t3;
    const double r = g.shoulder.x() + g.upper_arm.x() * std::cos(t2) + g.upper_arm.y() * std::sin(t2) +
                     g.forearm.x() * std::cos(t23) + g.forearm.y() * std::sin(t23);
    const double gamma = g.psi + g.alpha_u - t3;
    out[3 * k] = std::min(std::abs(t5), M_PI - std::abs(t5));
    out[3 * k + 1] = std::abs(r);
    out[3 * k + 2] = M_PI / 2 - std::abs(std::asin(std::clamp(std::sin(gamma), -1.0, 1.0)));
  }
}

// ---- numeric IK ----------------------------------------------------------------------------------

void ik_numeric(const RobotModel& model, const double* T, std::size_t n, const double* T_tip_tool, const double* seeds,
                const NumericIkOptions& opt, double* q_out, std::uint8_t* converged, std::uint8_t* in_limits) {
  const KDL::Chain& chain = model.kdl().chain;
  const unsigned dof = static_cast<unsigned>(model.dof());
  const auto& lim = model.limits();
  KDL::JntArray qmin(dof), qmax(dof), seed(dof), sol(dof);
  for (unsigned i = 0; i < dof; ++i) {
    qmin(i) = std::isfinite(lim[i].lower) ? lim[i].lower : -1e10;
    qmax(i) = std::isfinite(lim[i].upper) ? lim[i].upper : 1e10;
  }
  KDL::ChainFkSolverPos_recursive fk(chain);
  KDL::ChainIkSolverVel_pinv vel(chain);
  KDL::ChainIkSolverPos_LMA lma(chain, opt.eps, opt.max_iterations);
  KDL::ChainIkSolverPos_NR_JL nrjl(chain, qmin, qmax, fk, vel, static_cast<unsigned>(opt.max_iterations), opt.eps);
  KDL::ChainJntToJacSolver jac(chain);
  KDL::Jacobian J(dof);
  const Eigen::Isometry3d Ti = T_tip_tool ? detail::load_pose(T_tip_tool).inverse() : Eigen::Isometry3d::Identity();
  for (std::size_t k = 0; k < n; ++k) {
    const Eigen::Isometry3d target = detail::load_pose(T + 16 * k) * Ti;
    const Eigen::Matrix3d& R = target.linear();
    const KDL::Frame F(KDL::Rotation(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2)),
                       KDL::Vector(target.translation().x(), target.translation().y(), target.translation().z()));
    for (unsigned i = 0; i < dof; ++i) seed(i) = seeds[k * dof + i];
    if (opt.solver == IkSolver::KdlNrJl)
      nrjl.CartToJnt(seed, F, sol);
    else
      lma.CartToJnt(seed, F, sol);
    // KDL measures rotation errors with KDL::diff, which reads rotations below ~1e-6 rad as zero, so its
    // solutions stop short of 1e-9 rad. A few Gauss-Newton steps with an exact error (Eigen's
    // quaternion-based angle-axis) and KDL's Jacobian polish them; success is judged by that error,
    // never by the solver's return code (LMA reports "increment too small" on success).
    auto error_of = [&](const KDL::JntArray& qq, Eigen::Matrix<double, 6, 1>& e) {
      KDL::Frame got;
      fk.JntToCart(qq, got);
      Eigen::Matrix3d Rg;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) Rg(r, c) = got.M(r, c);
      const Eigen::AngleAxisd aa(R * Rg.transpose());
      e.head<3>() = target.translation() - Eigen::Vector3d(got.p.x(), got.p.y(), got.p.z());
      e.tail<3>() = aa.axis() * aa.angle();
    };
    Eigen::Matrix<double, 6, 1> e;
    bool finite = true;
    for (unsigned i = 0; i < dof; ++i) finite = finite && std::isfinite(sol(i));
    if (finite) {
      error_of(sol, e);
      for (int it = 0; it < 8 && e.norm() < 1e-3 &&
                       (e.head<3>().norm() >= 0.1 * opt.tolerance || e.tail<3>().norm() >= 0.1 * opt.tolerance);
           ++it) {
        jac.JntToJac(sol, J);
        const Eigen::VectorXd dq = J.data.completeOrthogonalDecomposition().solve(e);
        for (unsigned i = 0; i < dof; ++i) sol(i) += dq(i);
        error_of(sol, e);
      }
    }
    bool ok = finite && e.head<3>().norm() < opt.tolerance && e.tail<3>().norm() < opt.tolerance;
    bool inl = true;
    for (unsigned i = 0; i < dof; ++i)
      inl = inl && sol(i) >= lim[i].lower - kLimitTolerance && sol(i) <= lim[i].upper + kLimitTolerance;
    for (unsigned i = 0; i < dof; ++i) q_out[k * dof + i] = ok ? sol(i) : std::numeric_limits<double>::quiet_NaN();
    if (converged) converged[k] = ok;
    if (in_limits) in_limits[k] = ok && inl;
  }
}

// ---- RCONF ---------------------------------------------------------------------------------------

void rconf_batch(const ArmGeometry& g, const RconfConvention& c, const double* q, std::size_t n, std::int8_t* out) {
  const double psi = g.psi, alpha_u = g.alpha_u;
  auto turn = [&](double a) -> std::int8_t { return (c.turn_signed ? a : std::abs(a)) >= c.turn_threshold - 1e-12; };
  for (std::size_t k = 0; k < n; ++k) {
    const double* qk = q + 6 * k;
    double th[6];
    for (int i = 0; i < 6; ++i) th[i] = g.sign[i] * qk[i];
    int flip;
    if (c.flip_rule == RconfConvention::FlipRule::RRange) {
      const double r = wrap_pi(qk[3]);
      flip = (r > -M_PI / 2 && r <= M_PI / 2) ? 0 : 1;
    } else {
      flip = qk[4] >= 0 ? 0 : 1;
    }
    if (c.invert_flip) flip = 1 - flip;
    const double gamma = psi + alpha_u - th[2];
    int lower = std::cos(gamma) >= 0 ? 0 : 1;
    if (c.invert_elbow) lower = 1 - lower;
    // Radial coordinate of the wrist centre along the arm's heading (theta1).
    const double t2 = th[1], t23 = th[1] + th[2];
    const double r = g.shoulder.x() + g.upper_arm.x() * std::cos(t2) + g.upper_arm.y() * std::sin(t2) +
                     g.forearm.x() * std::cos(t23) + g.forearm.y() * std::sin(t23);
    int rear = r >= 0 ? 0 : 1;
    if (c.invert_front) rear = 1 - rear;
    std::int8_t* o = out + 6 * k;
    o[0] = static_cast<std::int8_t>(flip);
    o[1] = static_cast<std::int8_t>(lower);
    o[2] = static_cast<std::int8_t>(rear);
    o[3] = turn(qk[3]);
    o[4] = turn(qk[5]);
    o[5] = turn(qk[0]);
  }
}

}  // namespace hp6glue
