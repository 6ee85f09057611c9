// Robot model and kinematics: URDF loading, FK against an independently coded DH table, error cases.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "hp6glue/error.hpp"
#include "hp6glue/robot_model.hpp"

using namespace hp6glue;

namespace {

const std::string kHp6 = std::string(HP6GLUE_DATA_DIR) + "/robots/motoman_hp6/motoman_hp6.urdf";
constexpr double kPi = 3.14159265358979323846;

// Standard DH table of the HP6 (a, alpha, d, theta = sign * q + offset), derived by hand for the URDF's
// joint senses and zero (docs/kinematics.md); the flange is frame 6 followed by a fixed re-labelling.
Eigen::Isometry3d dh_flange(const double* q) {
  const double a[6] = {0.150, 0.570, 0.155, 0, 0, 0};
  const double alpha[6] = {-kPi / 2, 0, -kPi / 2, -kPi / 2, kPi / 2, 0};
  const double d[6] = {0.450, 0, 0, 0.640, 0, 0.095};
  const double sign[6] = {1, 1, -1, -1, 1, -1};
  const double offset[6] = {0, -kPi / 2, 0, 0, 0, 0};
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  for (int i = 0; i < 6; ++i) {
    const double th = sign[i] * q[i] + offset[i];
    const double ct = std::cos(th), st = std::sin(th), ca = std::cos(alpha[i]), sa = std::sin(alpha[i]);
    Eigen::Matrix4d A;
    A << ct, -st * ca, st * sa, a[i] * ct, st, ct * ca, -ct * sa, a[i] * st, 0, sa, ca, d[i], 0, 0, 0, 1;
    T = T * A;
  }
  Eigen::Matrix4d C = Eigen::Matrix4d::Identity();  // flange axes (x fwd, y left, z up at zero) in frame 6
  C.block<3, 3>(0, 0) << 0, 0, 1, 0, -1, 0, 1, 0, 0;
  Eigen::Isometry3d out;
  out.matrix() = T * C;
  return out;
}

RobotModel hp6(const std::string& tip = "tool0") { return RobotModel::from_urdf_file(kHp6, "base_link", tip); }

}  // namespace

TEST(RobotModel, LoadsHp6Chain) {
  const RobotModel m = hp6();
  EXPECT_EQ(m.dof(), 6u);
  const std::vector<std::string> joints{"joint_1_s", "joint_2_l", "joint_3_u", "joint_4_r", "joint_5_b", "joint_6_t"};
  EXPECT_EQ(m.joint_names(), joints);
  const std::vector<std::string> links{"base_link", "link_1_s", "link_2_l", "link_3_u", "link_4_r",
                                       "link_5_b",  "link_6_t", "flange",   "tool0"};
  EXPECT_EQ(m.link_names(), links);
  EXPECT_NEAR(m.limits()[0].upper, 170 * kPi / 180, 1e-12);
  EXPECT_NEAR(m.limits()[2].upper, 250 * kPi / 180, 1e-12);
  EXPECT_EQ(m.collision_geometry().size(), 7u);
  for (const auto& g : m.collision_geometry()) {
    EXPECT_EQ(g.type, CollisionGeometry::Type::Mesh);
    EXPECT_TRUE(g.mesh_path.front() == '/') << g.mesh_path;
  }
}

TEST(RobotModel, ZeroPoseMatchesPublishedDimensions) {
  const RobotModel m = hp6();
  const double q[6] = {0, 0, 0, 0, 0, 0};
  const Eigen::Isometry3d T = m.fk(q, "flange");
  EXPECT_NEAR((T.translation() - Eigen::Vector3d(0.885, 0, 1.175)).norm(), 0, 1e-12);
  // tool0: z out of the flange face (base +x at zero).
  const Eigen::Isometry3d T0 = m.fk(q);
  EXPECT_NEAR((T0.linear().col(2) - Eigen::Vector3d(1, 0, 0)).norm(), 0, 1e-12);
}

TEST(RobotModel, FkAgreesWithIndependentDh) {
  const RobotModel m = hp6("flange");
  std::mt19937_64 rng(7);
  double worst = 0;
  for (int k = 0; k < 10000; ++k) {
    double q[6];
    for (int i = 0; i < 6; ++i) {
      std::uniform_real_distribution<double> u(m.limits()[i].lower, m.limits()[i].upper);
      q[i] = u(rng);
    }
    const Eigen::Isometry3d a = m.fk(q), b = dh_flange(q);
    worst = std::max(worst, (a.matrix() - b.matrix()).cwiseAbs().maxCoeff());
    // link_poses ends with the same tip pose.
    const auto poses = m.link_poses(q);
    worst = std::max(worst, (poses.back().matrix() - a.matrix()).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 1e-12);
}

TEST(RobotModel, RejectsBadChains) {
  EXPECT_THROW(RobotModel::from_urdf_file(kHp6, "base_link", "nope"), InputError);
  EXPECT_THROW(RobotModel::from_urdf_file(kHp6, "tool0", "base_link"), InputError);
  EXPECT_THROW(RobotModel::from_urdf_file("/nonexistent.urdf", "a", "b"), InputError);
  EXPECT_THROW(RobotModel::from_urdf_string("<robot>", "a", "b", ""), InputError);
  const std::string missing_mesh = R"(<robot name="r"><link name="a"/><link name="b"><collision><geometry>
      <mesh filename="package://nopkg/x.stl"/></geometry></collision></link>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>)";
  EXPECT_THROW(RobotModel::from_urdf_string(missing_mesh, "a", "b", "/tmp"), InputError);
  try {
    RobotModel::from_urdf_file(kHp6, "link_2_l", "link_1_s");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("motoman_hp6.urdf"), std::string::npos) << e.what();
  }
}

TEST(RobotModel, ResolvesPackageUrisAndPrimitives) {
  const std::string xml = R"(<robot name="r"><link name="a"/><link name="b"><collision>
      <origin xyz="0 0 0.5"/><geometry><mesh filename="package://motoman_hp6/meshes/link_2_l.stl" scale="2 2 2"/>
      </geometry></collision><collision><geometry><cylinder radius="0.1" length="0.3"/></geometry></collision></link>
      <joint name="j" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint></robot>)";
  const RobotModel m = RobotModel::from_urdf_string(xml, "a", "b", std::string(HP6GLUE_DATA_DIR) + "/robots/motoman_hp6");
  ASSERT_EQ(m.collision_geometry().size(), 2u);
  EXPECT_NE(m.collision_geometry()[0].mesh_path.find("meshes/link_2_l.stl"), std::string::npos);
  EXPECT_DOUBLE_EQ(m.collision_geometry()[0].scale.x(), 2.0);
  EXPECT_DOUBLE_EQ(m.collision_geometry()[0].origin.translation().z(), 0.5);
  EXPECT_EQ(m.collision_geometry()[1].type, CollisionGeometry::Type::Cylinder);
  EXPECT_DOUBLE_EQ(m.collision_geometry()[1].size.y(), 0.3);
  EXPECT_TRUE(std::isinf(m.limits()[0].upper));
}

TEST(RobotModel, SetLimitsValidates) {
  RobotModel m = hp6();
  auto lim = m.limits();
  lim[0].upper = 1.0;
  m.set_limits(lim);
  EXPECT_DOUBLE_EQ(m.limits()[0].upper, 1.0);
  lim[1].lower = 5;
  EXPECT_THROW(m.set_limits(lim), InvalidArgument);
  EXPECT_THROW(m.set_limits({}), InvalidArgument);
}
