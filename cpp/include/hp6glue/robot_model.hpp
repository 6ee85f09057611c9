// A serial robot arm loaded from URDF (urdfdom) with its KDL chain kept private: joints, limits, link
// frames, collision geometry, and forward kinematics to every link of the chain.
//
// Conventions: SI units (m, rad, rad/s). Poses are T_base_x (pose of frame x in the chain's base link).
// Joint vectors hold the movable (revolute, continuous, prismatic) joints from base to tip, in order.
// Batched buffers are row-major: n configurations of dof() doubles; 4x4 poses are 16 doubles each.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace hp6glue {

struct JointLimits {
  double lower;     ///< rad (m for a prismatic joint)
  double upper;     ///< rad (m)
  double velocity;  ///< rad/s (m/s)
};

/// One <collision> element of a link of the chain.
struct CollisionGeometry {
  std::string link;
  enum class Type { Mesh, Box, Cylinder, Sphere } type = Type::Mesh;
  std::string mesh_path;           ///< absolute path (package:// and relative paths resolved against the URDF dir)
  Eigen::Vector3d scale{1, 1, 1};  ///< mesh scale
  Eigen::Vector3d size{0, 0, 0};   ///< box x,y,z / cylinder (radius, length, 0) / sphere (radius, 0, 0)
  Eigen::Isometry3d origin = Eigen::Isometry3d::Identity();  ///< pose of the geometry in the link frame
};

/// A joint of the chain between link_names()[i] and link_names()[i + 1] (fixed joints included).
struct ChainJoint {
  enum class Type { Fixed, Revolute, Continuous, Prismatic } type = Type::Fixed;
  std::string name;
  std::string parent_link;
  std::string child_link;
  Eigen::Isometry3d origin = Eigen::Isometry3d::Identity();  ///< T_parent_joint (URDF <origin>)
  Eigen::Vector3d axis{1, 0, 0};                             ///< unit axis in the joint frame
  int q_index = -1;                                          ///< index in q, -1 for a fixed joint
};

class RobotModel {
 public:
  /// Loads the serial chain from `base` to `tip`. Throws InputError naming the file for an unreadable or
  /// invalid URDF, unknown links, a tip not below the base, a floating/planar/mimic joint on the chain, or
  /// a collision mesh file that does not exist.
  static RobotModel from_urdf_file(const std::string& path, const std::string& base, const std::string& tip);
  /// Same from URDF text; relative mesh paths resolve against base_dir ("" = the working directory).
  static RobotModel from_urdf_string(const std::string& xml, const std::string& base, const std::string& tip,
                                     const std::string& base_dir);

  const std::string& name() const { return name_; }
  std::size_t dof() const { return joint_names_.size(); }
  const std::vector<std::string>& joint_names() const { return joint_names_; }
  /// Every link from base to tip, in order (base first, tip last).
  const std::vector<std::string>& link_names() const { return link_names_; }
  /// The joints between consecutive links (link_names().size() - 1 of them, fixed ones included).
  const std::vector<ChainJoint>& chain_joints() const { return chain_joints_; }
  const std::vector<JointLimits>& limits() const { return limits_; }
  /// Replaces every joint's limits (cell overrides). Throws InvalidArgument for a wrong count,
  /// lower > upper or a non-positive velocity.
  void set_limits(const std::vector<JointLimits>& limits);
  const std::vector<CollisionGeometry>& collision_geometry() const { return collision_; }

  /// Names usable as `frame`: every chain link plus links fixed (by fixed joints only) to a chain link.
  std::vector<std::string> frame_names() const;
  bool has_frame(const std::string& frame) const;
  const std::string& base() const { return link_names_.front(); }
  const std::string& tip() const { return link_names_.back(); }

  /// Pose in the base of each link_names()[i] (base = identity) for one configuration q[dof()].
  std::vector<Eigen::Isometry3d> link_poses(const double* q) const;
  /// Pose of `frame` (default: the tip) in the base. Throws InvalidArgument for an unknown frame.
  Eigen::Isometry3d fk(const double* q, const std::string& frame = "") const;

  /// Batched: q (n x dof) -> out (n x link_names().size() x 16), row-major 4x4 per link.
  void link_poses_batch(const double* q, std::size_t n, double* out) const;
  /// Batched: q (n x dof) -> out (n x 16), pose of `frame` in the base.
  void fk_batch(const double* q, std::size_t n, const std::string& frame, double* out) const;

  /// The chain link a frame is fixed to (index into link_names()) and T_link_frame.
  std::pair<std::size_t, Eigen::Isometry3d> frame_anchor(const std::string& frame) const {
    const FrameRef& f = frame_ref(frame);
    return {f.link_index, f.offset};
  }

  /// Opaque KDL data (kinematics.cpp); users never need it.
  struct Kdl;
  const Kdl& kdl() const { return *kdl_; }

 private:
  struct FrameRef {
    std::string name;
    std::size_t link_index;    // chain link the frame is fixed to
    Eigen::Isometry3d offset;  // T_link_frame
  };
  const FrameRef& frame_ref(const std::string& frame) const;

  std::string name_;
  std::vector<std::string> joint_names_;
  std::vector<std::string> link_names_;
  std::vector<ChainJoint> chain_joints_;
  std::vector<JointLimits> limits_;
  std::vector<CollisionGeometry> collision_;
  std::vector<FrameRef> frames_;  // chain links first (offset identity), then fixed descendants
  std::shared_ptr<const Kdl> kdl_;
};

/// Row-major 4x4 of an isometry into 16 doubles.
void store_pose(const Eigen::Isometry3d& T, double* out16);

}  // namespace hp6glue
