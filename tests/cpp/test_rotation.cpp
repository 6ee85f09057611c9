// Unit tests of rotation.hpp: known matrices, round trips, gimbal lock, quaternion helpers.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "hp6glue/error.hpp"
#include "hp6glue/rotation.hpp"

using namespace hp6glue;
constexpr double kPi = 3.14159265358979323846;

namespace {
Eigen::Matrix3d Rz(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }
Eigen::Matrix3d Ry(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d Rx(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }
}  // namespace

TEST(Rotation, PolhemusIsRzRyRx) {
  const double az = 0.3, el = -0.7, roll = 2.1;
  EXPECT_LT((polhemus_to_matrix(az, el, roll) - Rz(az) * Ry(el) * Rx(roll)).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(Rotation, MotomanIsTheSameMatrixRelabelled) {
  const double a = 0.4, b = 0.2, c = -1.3;
  EXPECT_LT((motoman_to_matrix(c, b, a) - polhemus_to_matrix(a, b, c)).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(Rotation, EulerRoundTripRandom) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-kPi, kPi), v(-kPi / 2, kPi / 2);
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Matrix3d R = zyx_to_matrix(u(rng), v(rng), u(rng));
    const Eigen::Vector3d a = matrix_to_zyx(R);
    EXPECT_LT((zyx_to_matrix(a[0], a[1], a[2]) - R).cwiseAbs().maxCoeff(), 1e-14);
  }
}

TEST(Rotation, GimbalLockCanonicalRollZero) {
  for (double el : {kPi / 2, -kPi / 2}) {
    const Eigen::Matrix3d R = zyx_to_matrix(0.8, el, -0.5);
    const Eigen::Vector3d a = matrix_to_zyx(R);
    EXPECT_NEAR(a[2], 0.0, 1e-12);
    EXPECT_NEAR(a[1], el, 1e-12);
    EXPECT_LT((zyx_to_matrix(a[0], a[1], a[2]) - R).cwiseAbs().maxCoeff(), 1e-14);
  }
}

TEST(Rotation, QuaternionKnownAnswer) {
  // 90 deg about z: q = (cos 45, 0, 0, sin 45).
  const Eigen::Vector4d q = matrix_to_quat(Rz(kPi / 2));
  EXPECT_NEAR(q[0], std::sqrt(0.5), 1e-15);
  EXPECT_NEAR(q[3], std::sqrt(0.5), 1e-15);
  // 180 deg about x: w = 0, x = 1 (canonical sign picks x > 0 when w == 0 from Shepperd's branch).
  const Eigen::Vector4d h = matrix_to_quat(Rx(kPi));
  EXPECT_NEAR(std::abs(h[1]), 1.0, 1e-15);
  EXPECT_LT((quat_to_matrix(h) - Rx(kPi)).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(Rotation, RotvecSmallAndLargeAngles) {
  for (double angle : {1e-12, 1e-7, 1e-3, 1.0, 3.0, kPi - 1e-9}) {
    const Eigen::Vector3d axis = Eigen::Vector3d(1, -2, 0.5).normalized();
    const Eigen::Vector3d v = matrix_to_rotvec(Eigen::AngleAxisd(angle, axis).toRotationMatrix());
    EXPECT_NEAR(v.norm(), angle, 1e-12 * std::max(1.0, angle));
    EXPECT_LT((rotvec_to_matrix(v) - Eigen::AngleAxisd(angle, axis).toRotationMatrix()).cwiseAbs().maxCoeff(), 1e-14);
  }
}

TEST(Rotation, SlerpMidpointAndAverage) {
  const Eigen::Vector4d a = matrix_to_quat(Rz(0.0)), b = matrix_to_quat(Rz(1.0));
  const Eigen::Vector4d m = quat_slerp(a, b, 0.5);
  EXPECT_LT((quat_to_matrix(m) - Rz(0.5)).cwiseAbs().maxCoeff(), 1e-14);
  // The average of +-0.2 rad about z (one quaternion sign-flipped) is the identity.
  const Eigen::Vector4d p = matrix_to_quat(Rz(0.2)), n = -matrix_to_quat(Rz(-0.2));
  double qs[8] = {p[0], p[1], p[2], p[3], n[0], n[1], n[2], n[3]};
  const Eigen::Vector4d avg = quat_average(qs, nullptr, 2);
  EXPECT_NEAR(avg[0], 1.0, 1e-14);
  EXPECT_NEAR(quat_angle_between(a, b), 1.0, 1e-14);
}

TEST(Rotation, RejectsNonRotations) {
  double R[9] = {1, 0, 0, 0, 1, 0, 0, 0, -1};  // a reflection
  EXPECT_THROW(check_rotation_matrices(R, 1, "R"), InvalidArgument);
  double q[4] = {0, 0, 0, 0};
  EXPECT_THROW(check_quaternions(q, 1, "q"), InvalidArgument);
  double a[3] = {0, NAN, 0};
  try {
    check_finite(a, 1, 3, "angles");
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("angles[0]"), std::string::npos);
  }
}
