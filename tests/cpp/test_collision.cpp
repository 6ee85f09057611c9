// Unit tests of mesh.hpp, collision.hpp and robot_scene.hpp: analytic distances of primitives and meshes, witness
// points, the broad phase, allowed and clearance pairs, and mesh files that must be rejected.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "hp6glue/collision.hpp"
#include "hp6glue/error.hpp"
#include "hp6glue/mesh.hpp"
#include "hp6glue/robot_scene.hpp"

using namespace hp6glue;

namespace {

Eigen::Isometry3d at(double x, double y, double z, double yaw = 0.0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

// Closed box mesh with edge lengths `size`, centred.
TriangleMesh box_mesh(const Eigen::Vector3d& size) {
  std::vector<Eigen::Vector3d> v;
  for (int i = 0; i < 8; ++i)
    v.emplace_back((i & 1 ? 0.5 : -0.5) * size.x(), (i & 2 ? 0.5 : -0.5) * size.y(), (i & 4 ? 0.5 : -0.5) * size.z());
  std::vector<Eigen::Vector3i> t = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                                    {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return make_mesh(v, t, "box");
}

// One folder per test process (ctest runs each test in its own), removed when the process exits.
const std::filesystem::path& temp_dir() {
  static const struct Dir {
    std::filesystem::path path =
        std::filesystem::temp_directory_path() / ("hp6glue_test_collision_" + std::to_string(::getpid()));
    Dir() { std::filesystem::create_directories(path); }
    ~Dir() {
      std::error_code ignored;
      std::filesystem::remove_all(path, ignored);
    }
  } dir;
  return dir.path;
}

std::filesystem::path temp_file(const std::string& name, const std::string& text) {
  auto p = temp_dir() / name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

// Two bodies on two moving frames; returns the distance with frame poses Ta, Tb.
DistanceResult two_body_distance(const Shape& a, const Shape& b, const Eigen::Isometry3d& Ta,
                                 const Eigen::Isometry3d& Tb) {
  CollisionScene s;
  const int fa = s.add_frame("a"), fb = s.add_frame("b");
  s.add_body("A", fa, a);
  s.add_body("B", fb, b);
  const Eigen::Isometry3d poses[2] = {Ta, Tb};
  return s.distance(poses);
}

}  // namespace

TEST(Collision, SphereSphereDistance) {
  auto r = two_body_distance(Shape::sphere(0.2), Shape::sphere(0.3), at(0, 0, 0), at(1, 0, 0));
  EXPECT_NEAR(r.distance, 0.5, 1e-9);
  EXPECT_LT((r.point_a - Eigen::Vector3d(0.2, 0, 0)).norm(), 1e-6);
  EXPECT_LT((r.point_b - Eigen::Vector3d(0.7, 0, 0)).norm(), 1e-6);
}

TEST(Collision, BoxBoxRotatedDistance) {
  // A unit cube turned 45 degrees about z points a vertical edge at the other cube's face.
  auto r = two_body_distance(Shape::box({1, 1, 1}), Shape::box({1, 1, 1}), at(0, 0, 0), at(3, 0.1, 0, M_PI / 4));
  EXPECT_NEAR(r.distance, 3.0 - 0.5 * std::sqrt(2.0) - 0.5, 1e-6);
  EXPECT_NEAR(r.point_a.x(), 0.5, 1e-6);
  EXPECT_NEAR(r.point_b.x(), 3.0 - 0.5 * std::sqrt(2.0), 1e-6);
}

TEST(Collision, SphereBoxEdgeDistance) {
  auto r = two_body_distance(Shape::box({1, 1, 1}), Shape::sphere(0.1), at(0, 0, 0), at(1, 1, 0.2));
  EXPECT_NEAR(r.distance, std::sqrt(0.5) - 0.1, 1e-6);
}

TEST(Collision, CylinderAboveTableDistance) {
  // Nozzle-like cylinder (axis z) standing 3 mm above a table top at z = 0.
  auto r =
      two_body_distance(Shape::box({2, 2, 0.04}), Shape::cylinder(0.01, 0.1), at(0, 0, -0.02), at(0.3, 0.2, 0.053));
  EXPECT_NEAR(r.distance, 0.003, 1e-6);
}

TEST(Collision, MeshMeshDistanceAndWitnesses) {
  auto r = two_body_distance(Shape::from_mesh(box_mesh({1, 1, 1})), Shape::from_mesh(box_mesh({0.5, 0.5, 0.5})),
                             at(0.2, -0.1, 0.3), at(1.7, 0.3, 0.2, M_PI / 4));
  const double expect = 1.7 - 0.25 * std::sqrt(2.0) - 0.7;
  EXPECT_NEAR(r.distance, expect, 1e-9);
  EXPECT_NEAR(r.point_a.x(), 0.7, 1e-9);  // witness points in the scene frame
  EXPECT_NEAR(r.point_b.x(), 1.7 - 0.25 * std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(r.point_b.y(), 0.3, 1e-9);
}

TEST(Collision, MeshSphereDistance) {
  auto r = two_body_distance(Shape::from_mesh(box_mesh({1, 1, 1})), Shape::sphere(0.05), at(0, 0, 0),
                             at(0, 0, 0.5 + 0.05 + 0.0042));
  EXPECT_NEAR(r.distance, 0.0042, 1e-6);
}

TEST(Collision, ContactReportsZeroAndPair) {
  CollisionScene s;
  const int f = s.add_frame("link");
  const int table = s.add_body("table", 0, Shape::box({2, 2, 0.1}), at(0, 0, -0.05));
  const int link = s.add_body("link", f, Shape::from_mesh(box_mesh({0.1, 0.1, 0.4})));
  Eigen::Isometry3d pose = at(0.5, 0, 0.25);  // 5 cm above the table
  auto c = s.check(&pose);
  EXPECT_FALSE(c.collision);
  EXPECT_NEAR(s.distance(&pose).distance, 0.05, 1e-9);
  pose = at(0.5, 0, 0.19);  // 1 cm into it
  c = s.check(&pose);
  ASSERT_TRUE(c.collision);
  EXPECT_EQ(std::min(c.body_a, c.body_b), table);
  EXPECT_EQ(std::max(c.body_a, c.body_b), link);
  EXPECT_EQ(s.distance(&pose).distance, 0.0);
  s.allow(table, link);
  EXPECT_FALSE(s.check(&pose).collision);
  EXPECT_TRUE(s.active_pairs().empty());
}

TEST(Collision, ClearancePairFailsBelowMargin) {
  CollisionScene s;
  const int f = s.add_frame("tool");
  const int glass = s.add_body("glass", 0, Shape::from_mesh(box_mesh({1, 1, 0.004})), at(0, 0, -0.002));
  const int tip = s.add_body("nozzle", f, Shape::cylinder(0.002, 0.02));
  s.set_clearance(glass, tip, 0.003);
  Eigen::Isometry3d pose = at(0.1, 0.1, 0.01 + 0.004);  // 4 mm stand-off
  EXPECT_FALSE(s.check(&pose).collision);
  pose = at(0.1, 0.1, 0.01 + 0.002);  // 2 mm: clear of contact but under the 3 mm margin
  auto c = s.check(&pose);
  EXPECT_TRUE(c.collision);
  EXPECT_TRUE(c.clearance_violation);
  EXPECT_NEAR(c.distance, 0.002, 1e-6);
  s.set_clearance(glass, tip, 0.0);
  EXPECT_FALSE(s.check(&pose).collision);
}

TEST(Collision, SameFrameAndFixedPairsAreNotChecked) {
  CollisionScene s;
  const int f = s.add_frame("link");
  s.add_body("a", f, Shape::sphere(0.1));
  s.add_body("b", f, Shape::sphere(0.1));  // overlapping, same frame
  s.add_body("table", 0, Shape::box({1, 1, 1}));
  s.add_body("fixture", 0, Shape::box({1, 1, 1}));  // overlapping fixed bodies
  EXPECT_EQ(s.active_pairs().size(), 4u);
  Eigen::Isometry3d pose = at(0, 0, 2);
  EXPECT_FALSE(s.check(&pose).collision);
}

TEST(Mesh, LoadsAsciiStlAndObjWithScale) {
  const auto stl = temp_file("tet.stl",
                             "solid t\n"
                             "facet normal 0 0 -1\nouter loop\nvertex 0 0 0\nvertex 0 10 0\nvertex 10 0 0\nendloop\n"
                             "endfacet\nfacet normal 0 -1 0\nouter loop\nvertex 0 0 0\nvertex 10 0 0\nvertex 0 0 10\n"
                             "endloop\nendfacet\nendsolid t\n");
  TriangleMesh m = load_mesh(stl.string(), Eigen::Vector3d::Constant(0.001));
  EXPECT_EQ(m.triangles.size(), 2u);
  EXPECT_NEAR(m.max_corner().x(), 0.01, 1e-12);
  const auto obj = temp_file("quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n");
  m = load_mesh(obj.string());
  EXPECT_EQ(m.triangles.size(), 2u);  // the quad is triangulated
}

TEST(Mesh, RejectsBadFilesNamingThem) {
  auto expect_input_error = [](const std::string& path, const std::string& what) {
    try {
      load_mesh(path);
      ADD_FAILURE() << path << " was accepted";
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(path), std::string::npos) << msg;
      EXPECT_NE(msg.find(what), std::string::npos) << msg;
    }
  };
  expect_input_error("/nonexistent/dir/gun.stl", "does not exist");
  expect_input_error(temp_file("empty.stl", "").string(), "empty");
  expect_input_error(temp_file("notes.obj", "this is not a mesh at all\n").string(), "");
  expect_input_error(temp_file("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n").string(), "");
  expect_input_error(temp_file("flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n").string(), "");
  expect_input_error(temp_file("points.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\n").string(), "");
}

namespace {

// A small test arm: yaw joint at 0.3 m height, two pitch joints (links of 0.5 m and 0.4 m along x),
// a fixed tip frame. Links: base, link1 (yaw), link2 (pitch), link3 (pitch), tip (fixed to link3).
ChainKinematics test_arm() {
  ChainKinematics c;
  c.dof = 3;
  c.link_names = {"base", "link1", "link2", "link3", "tip"};
  c.link_poses = [](const double* q, Eigen::Isometry3d* P) {
    P[0] = Eigen::Isometry3d::Identity();
    P[1] = at(0, 0, 0.3, q[0]);
    P[2] = P[1] * Eigen::Isometry3d(Eigen::AngleAxisd(q[1], Eigen::Vector3d::UnitY()));
    Eigen::Isometry3d j3 = Eigen::Isometry3d::Identity();
    j3.translation() = Eigen::Vector3d(0.5, 0, 0);
    j3.linear() = Eigen::AngleAxisd(q[2], Eigen::Vector3d::UnitY()).toRotationMatrix();
    P[3] = P[2] * j3;
    P[4] = P[3] * at(0.4, 0, 0);
  };
  return c;
}

RobotScene test_arm_scene() {
  RobotScene r(test_arm(), {0.0, 0.0, 0.0});
  r.add_link_body("base", "base_body", Shape::cylinder(0.1, 0.1), at(0, 0, 0.05));
  r.add_link_body("link2", "link2_body", Shape::from_mesh(box_mesh({0.5, 0.08, 0.08})), at(0.25, 0, 0));
  r.add_link_body("link3", "link3_body", Shape::box({0.4, 0.06, 0.06}), at(0.2, 0, 0));
  r.add_link_body("tip", "tool", Shape::sphere(0.04));
  r.scene().add_body("table", 0, Shape::box({3, 3, 0.1}), at(0, 0, -0.05));
  r.allow_adjacent();
  return r;
}

}  // namespace

TEST(RobotScene, AdjacentLinksAllowedOthersChecked) {
  RobotScene r = test_arm_scene();
  const auto& s = r.scene();
  const int base = s.body_index("base_body"), l2 = s.body_index("link2_body"), l3 = s.body_index("link3_body"),
            tool = s.body_index("tool"), table = s.body_index("table");
  EXPECT_FALSE(s.allowed(base, l2));  // two joints apart (link1 carries no body)
  EXPECT_TRUE(s.allowed(l2, l3));
  EXPECT_TRUE(s.allowed(l3, tool));       // rigid
  EXPECT_FALSE(s.allowed(l2, tool));      // the tool sits on the tip frame, not on link3's joint
  EXPECT_EQ(s.body_frame(base), 0);       // the base is part of the fixed scene...
  for (const auto& p : s.active_pairs())  // ... so base and table are never paired
    EXPECT_FALSE((p.first == base && p.second == table) || (p.first == table && p.second == base));
}

TEST(RobotScene, ArmDrivenIntoTableReportsThePair) {
  RobotScene r = test_arm_scene();
  const double q[2][3] = {{0.3, 0.2, -0.1}, {0.3, 0.7, -1.4}};  // clear; link2's end 2 cm into the table
  CheckResult out[2];
  r.check(&q[0][0], 2, out);
  EXPECT_FALSE(out[0].collision);
  ASSERT_TRUE(out[1].collision);
  const auto& s = r.scene();
  EXPECT_EQ(std::min(out[1].body_a, out[1].body_b), s.body_index("link2_body"));
  EXPECT_EQ(std::max(out[1].body_a, out[1].body_b), s.body_index("table"));
  DistanceResult d[1];
  r.distance(&q[0][0], 1, d);
  // The tool sphere is the lowest point at q[0]: tip at z = 0.3 - 0.5 sin(0.2) - 0.4 sin(0.1), minus r.
  EXPECT_NEAR(d[0].distance, 0.3 - 0.5 * std::sin(0.2) - 0.4 * std::sin(0.1) - 0.04, 1e-6);
}

TEST(RobotScene, MotionCheckCatchesThinWallBetweenWaypoints) {
  RobotScene r = test_arm_scene();
  // A 5 mm wall across the arm's sweep; the two waypoints are 0.3 rad (0.27 m at the tool) apart.
  r.scene().add_body("wall", 0, Shape::box({0.2, 0.005, 0.2}), at(0.7, 0, 0.3));
  const double q[2][3] = {{-0.15, 0, 0}, {0.15, 0, 0}};
  CheckResult ends[2];
  r.check(&q[0][0], 2, ends);
  EXPECT_FALSE(ends[0].collision);  // a waypoint-only check passes...
  EXPECT_FALSE(ends[1].collision);
  const MotionResult m = r.check_motion(&q[0][0], 2, 0.001);  // ...the motion check does not
  ASSERT_TRUE(m.collision);
  EXPECT_EQ(m.segment, 0u);
  EXPECT_EQ(r.scene().body_name(std::max(m.contact.body_a, m.contact.body_b)), "wall");
  // Independent answer: link3's corner (x = 0.5 + 0.4, y = -0.03 in the arm) reaches the wall's face
  // y = -0.0025 first; the corner at radius sqrt(0.9^2 + 0.03^2) turns by atan2. Check by bracketing.
  auto state_collides = [&](double t) {
    const double qt[3] = {-0.15 + 0.3 * t, 0, 0};
    CheckResult c;
    r.check(qt, 1, &c);
    return c.collision;
  };
  EXPECT_TRUE(state_collides(m.fraction));
  for (double t = 0.0; t < m.fraction - 1e-4; t += 1e-4) ASSERT_FALSE(state_collides(t)) << t;
}

TEST(RobotScene, SweptBoundCoversEveryPointsPath) {
  RobotScene r = test_arm_scene();
  ChainKinematics arm = test_arm();
  const auto& s = r.scene();
  std::srand(7);
  auto rnd = [] { return 2.0 * std::rand() / RAND_MAX - 1.0; };
  for (int trial = 0; trial < 50; ++trial) {
    double a[3], b[3], dq[3];
    for (int j = 0; j < 3; ++j) {
      a[j] = 2 * rnd();
      b[j] = a[j] + 0.5 * rnd();
      dq[j] = b[j] - a[j];
    }
    for (const char* name : {"link2_body", "link3_body", "tool"}) {
      const int body = s.body_index(name);
      const double bound_any = r.swept_bound(body, dq);
      const double bound = r.swept_bound(body, a, b);  // configuration-dependent, tighter
      EXPECT_LE(bound, bound_any + 1e-12);
      // Path length of the body's farthest corners, by dense sampling (a lower bound of the truth).
      const Eigen::Vector3d h =
          s.body_shape(body).type == Shape::Type::Sphere
              ? Eigen::Vector3d::Constant(0.04)
              : Eigen::Vector3d(s.body_shape(body).type == Shape::Type::Box ? 0.5 * s.body_shape(body).size
                                                                            : Eigen::Vector3d(0.25, 0.04, 0.04));
      const int f = s.body_frame(body) - 1;
      for (int corner = 0; corner < 8; ++corner) {
        const Eigen::Vector3d p(corner & 1 ? h.x() : -h.x(), corner & 2 ? h.y() : -h.y(), corner & 4 ? h.z() : -h.z());
        Eigen::Isometry3d P[5];
        Eigen::Vector3d prev;
        double length = 0.0;
        for (int k = 0; k <= 400; ++k) {
          const double t = k / 400.0, q[3] = {a[0] + t * dq[0], a[1] + t * dq[1], a[2] + t * dq[2]};
          arm.link_poses(q, P);
          const Eigen::Vector3d x = P[f] * (s.body_pose(body) * p);
          if (k > 0) length += (x - prev).norm();
          prev = x;
        }
        EXPECT_LE(length, bound + 1e-9) << name;
      }
    }
  }
}
