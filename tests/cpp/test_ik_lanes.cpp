// The path IK's batched branch solver (detail::ik_branches_many: SIMD lanes where the CPU has them) against
// the scalar ik_branches, bit for bit, on random, singular and unreachable poses and every batch size up
// to two registers and a tail.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "../../cpp/src/kinematics_detail.hpp"
#include "hp6glue/kinematics.hpp"
#include "hp6glue/robot_model.hpp"

using namespace hp6glue;

namespace {

const std::string kHp6 = std::string(HP6GLUE_DATA_DIR) + "/robots/motoman_hp6/motoman_hp6.urdf";

std::uint64_t bits(double x) {
  std::uint64_t b;
  std::memcpy(&b, &x, sizeof b);
  return b;
}

std::vector<Eigen::Isometry3d> test_poses(const RobotModel& m, const ArmGeometry& g) {
  std::mt19937 rng(7);
  std::vector<Eigen::Isometry3d> out;
  for (int i = 0; i < 200; ++i) {
    double q[6];
    for (int j = 0; j < 6; ++j)
      q[j] = std::uniform_real_distribution<double>(m.limits()[j].lower, m.limits()[j].upper)(rng);
    if (i % 10 == 1) q[4] = 0;  // wrist singular: B = 0
    if (i % 10 == 2) q[2] = 0;  // elbow near its stretch
    out.push_back(arm_fk(g, q));
  }
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() << 5, 0, 0;  // unreachable: no branch exists
  out.push_back(far);
  Eigen::Isometry3d above = out[0];
  above.translation() << 0, 0, 1.2;  // wrist centre near the S axis (shoulder singular)
  out.push_back(above);
  return out;
}

}  // namespace

TEST(IkLanes, ManyPosesAtOnceEqualTheScalarBranchesBitForBit) {
  const RobotModel m = RobotModel::from_urdf_file(kHp6, "base_link", "tool0");
  const ArmGeometry g = *detect_arm_geometry(m);
  const std::vector<Eigen::Isometry3d> poses = test_poses(m, g);
  for (std::size_t batch :
       {std::size_t{1}, std::size_t{3}, std::size_t{8}, std::size_t{13}, std::size_t{17}, poses.size()}) {
    for (std::size_t first = 0; first + batch <= poses.size(); first += batch) {
      std::vector<detail::IkBranchSet> many(batch);
      detail::ik_branches_many(g, poses.data() + first, batch, many.data());
      for (std::size_t p = 0; p < batch; ++p) {
        double q[8][6], sing[8][3];
        bool exists[8];
        ik_branches(g, poses[first + p], q, exists, sing);
        for (int b = 0; b < 8; ++b) {
          ASSERT_EQ(many[p].exists[b], exists[b]) << "pose " << first + p << " branch " << b;
          for (int i = 0; i < 6; ++i) ASSERT_EQ(bits(many[p].q[b][i]), bits(q[b][i])) << "pose " << first + p;
          for (int i = 0; i < 3; ++i) ASSERT_EQ(bits(many[p].sing[b][i]), bits(sing[b][i])) << "pose " << first + p;
        }
      }
    }
  }
}
