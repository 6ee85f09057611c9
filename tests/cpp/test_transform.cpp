// Unit tests of transform.hpp: inversion, composition, the paper's frame chain, loop rejection.
#include <gtest/gtest.h>

#include "hp6glue/error.hpp"
#include "hp6glue/rotation.hpp"
#include "hp6glue/transform.hpp"

using namespace hp6glue;

TEST(Transform, InverseComposesToIdentity) {
  const Eigen::Isometry3d T = make_transform(zyx_to_matrix(0.3, 0.2, -0.1), {1, 2, 3});
  Eigen::Matrix<double, 4, 4, Eigen::RowMajor> M = T.matrix(), I;
  invert_batch(M.data(), 1, I.data());
  Eigen::Matrix<double, 4, 4, Eigen::RowMajor> P;
  compose_batch(M.data(), 1, I.data(), 1, P.data());
  EXPECT_LT((Eigen::Matrix4d(P) - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(Transform, PaperChainTES) {
  FrameGraph g;
  const Eigen::Isometry3d T_F_S = make_transform(zyx_to_matrix(0.5, 0, 0), {1.0, 0.3, 0.9});
  const Eigen::Isometry3d T_R_F = make_transform(Eigen::Matrix3d::Identity(), {-0.4, 0.1, 0});
  const Eigen::Isometry3d T_E_R = make_transform(zyx_to_matrix(0, 3.14159265358979, 0), {0.2, 0, 1.1});
  g.set("F", "S", T_F_S);
  g.set("R", "F", T_R_F);
  g.set("E", "R", T_E_R);
  const Eigen::Isometry3d T_E_S = g.get("E", "S");
  EXPECT_LT((T_E_S.matrix() - (T_E_R * T_R_F * T_F_S).matrix()).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT((g.get("S", "E").matrix() - T_E_S.inverse().matrix()).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_EQ(g.path("E", "S"), (std::vector<std::string>{"E", "R", "F", "S"}));
}

TEST(Transform, RejectsLoopsAndUnknownFrames) {
  FrameGraph g;
  g.set("a", "b", Eigen::Isometry3d::Identity());
  g.set("b", "c", Eigen::Isometry3d::Identity());
  EXPECT_THROW(g.set("a", "c", Eigen::Isometry3d::Identity()), InvalidArgument);
  EXPECT_NO_THROW(g.set("b", "a", Eigen::Isometry3d::Identity()));  // replacing an edge is fine
  EXPECT_THROW(g.get("a", "z"), InvalidArgument);
  g.set("x", "y", Eigen::Isometry3d::Identity());
  EXPECT_THROW(g.get("a", "x"), InvalidArgument);
}
