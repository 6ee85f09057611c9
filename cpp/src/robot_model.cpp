// URDF (urdfdom) -> serial chain from a named base to a named tip, KDL chain, and forward kinematics.
#include "hp6glue/robot_model.hpp"

#include <urdf_model/model.h>
#include <urdf_parser/urdf_parser.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <kdl/frames.hpp>
#include <kdl/joint.hpp>
#include <kdl/segment.hpp>
#include <limits>
#include <sstream>

#include "hp6glue/error.hpp"
#include "kdl_chain.hpp"

namespace fs = std::filesystem;

namespace hp6glue {
namespace {

Eigen::Isometry3d to_eigen(const urdf::Pose& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() =
      Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  return T;
}

KDL::Frame to_kdl(const Eigen::Isometry3d& T) {
  const Eigen::Matrix3d& R = T.linear();
  return KDL::Frame(KDL::Rotation(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2)),
                    KDL::Vector(T.translation().x(), T.translation().y(), T.translation().z()));
}

// Resolves a URDF mesh filename: file://, package://pkg/rest (rest looked up below the URDF directory
// and its ancestors, or below an ancestor directory named pkg), absolute or relative to base_dir.
std::string resolve_mesh(const std::string& filename, const std::string& base_dir, const std::string& source) {
  const fs::path base = base_dir.empty() ? fs::current_path() : fs::path(base_dir);
  std::vector<fs::path> candidates;
  const std::string pkg_prefix = "package://", file_prefix = "file://";
  if (filename.rfind(pkg_prefix, 0) == 0) {
    const std::string rest_all = filename.substr(pkg_prefix.size());
    const auto slash = rest_all.find('/');
    const std::string pkg = rest_all.substr(0, slash);
    const std::string rest = slash == std::string::npos ? "" : rest_all.substr(slash + 1);
    for (fs::path dir = fs::absolute(base); !dir.empty(); dir = dir.parent_path()) {
      if (dir.filename() == pkg) candidates.push_back(dir / rest);
      candidates.push_back(dir / pkg / rest);
      candidates.push_back(dir / rest);
      if (dir == dir.parent_path()) break;
    }
  } else if (filename.rfind(file_prefix, 0) == 0) {
    candidates.emplace_back(filename.substr(file_prefix.size()));
  } else {
    const fs::path p(filename);
    candidates.push_back(p.is_absolute() ? p : base / p);
  }
  for (const auto& c : candidates) {
    std::error_code ec;
    if (fs::is_regular_file(c, ec)) return fs::weakly_canonical(c).string();
  }
  throw InputError(source + ": collision mesh '" + filename + "' not found (looked in " +
                   (candidates.empty() ? std::string("nothing") : candidates.front().string()) + ")");
}

Eigen::Isometry3d joint_motion(const ChainJoint& j, double q) {
  Eigen::Isometry3d M = Eigen::Isometry3d::Identity();
  if (j.type == ChainJoint::Type::Prismatic) {
    M.translation() = j.axis * q;
  } else if (j.type != ChainJoint::Type::Fixed) {
    M.linear() = Eigen::AngleAxisd(q, j.axis).toRotationMatrix();
  }
  return M;
}

}  // namespace

void store_pose(const Eigen::Isometry3d& T, double* out) {
  const Eigen::Matrix4d& M = T.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) out[4 * r + c] = M(r, c);
}

RobotModel RobotModel::from_urdf_file(const std::string& path, const std::string& base, const std::string& tip) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot read the URDF file");
  std::stringstream buf;
  buf << in.rdbuf();
  const fs::path dir = fs::absolute(fs::path(path)).parent_path();
  try {
    return from_urdf_string(buf.str(), base, tip, dir.string());
  } catch (const InputError& e) {
    // Name the file rather than "<urdf string>".
    std::string msg = e.what();
    const std::string tag = "<urdf string>";
    if (msg.rfind(tag, 0) == 0) msg = path + msg.substr(tag.size());
    throw InputError(msg);
  }
}

namespace {

// The links from base to tip, base first; InputError unless tip is below base.
std::vector<urdf::LinkConstSharedPtr> chain_links(const urdf::ModelInterface& model, const std::string& base,
                                                  const std::string& tip, const std::string& src) {
  if (!model.getLink(base))
    throw InputError(src + ": base link '" + base + "' is not in robot '" + model.getName() + "'");
  if (!model.getLink(tip)) throw InputError(src + ": tip link '" + tip + "' is not in robot '" + model.getName() + "'");
  std::vector<urdf::LinkConstSharedPtr> up;  // walk up from the tip; the base must be met
  for (urdf::LinkConstSharedPtr l = model.getLink(tip); l; l = l->getParent()) {
    up.push_back(l);
    if (l->name == base) break;
  }
  if (up.back()->name != base)
    throw InputError(src + ": tip link '" + tip + "' is not below base link '" + base +
                     "': no serial chain between them");
  std::reverse(up.begin(), up.end());
  return up;
}

// The chain joint of a URDF joint: name, links, origin, type and unit axis (q_index is the caller's).
ChainJoint chain_joint(const urdf::Joint& uj, const std::string& parent, const std::string& child,
                       const std::string& src) {
  ChainJoint j;
  j.name = uj.name;
  j.parent_link = parent;
  j.child_link = child;
  j.origin = to_eigen(uj.parent_to_joint_origin_transform);
  if (uj.mimic) throw InputError(src + ": joint '" + uj.name + "' is a mimic joint: not a plain serial chain");
  switch (uj.type) {
    case urdf::Joint::FIXED:
      j.type = ChainJoint::Type::Fixed;
      return j;
    case urdf::Joint::REVOLUTE:
      j.type = ChainJoint::Type::Revolute;
      break;
    case urdf::Joint::CONTINUOUS:
      j.type = ChainJoint::Type::Continuous;
      break;
    case urdf::Joint::PRISMATIC:
      j.type = ChainJoint::Type::Prismatic;
      break;
    default:
      throw InputError(src + ": joint '" + uj.name + "' is floating or planar: not a serial chain of 1-DOF joints");
  }
  const Eigen::Vector3d axis(uj.axis.x, uj.axis.y, uj.axis.z);
  if (!(axis.norm() > 1e-12)) throw InputError(src + ": joint '" + uj.name + "' has a zero axis");
  j.axis = axis.normalized();
  return j;
}

// Limits of a movable joint: a continuous joint has none in position; any other needs its <limit>.
JointLimits joint_limits(const urdf::Joint& uj, ChainJoint::Type type, const std::string& src) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  JointLimits lim{-inf, inf, inf};
  if (uj.limits) {
    if (type != ChainJoint::Type::Continuous) {
      lim.lower = uj.limits->lower;
      lim.upper = uj.limits->upper;
    }
    if (uj.limits->velocity > 0) lim.velocity = uj.limits->velocity;
  } else if (type != ChainJoint::Type::Continuous) {
    throw InputError(src + ": joint '" + uj.name + "' has no <limit>");
  }
  if (lim.lower > lim.upper) throw InputError(src + ": joint '" + uj.name + "' has lower limit > upper limit");
  return lim;
}

// The KDL joint of a chain joint (None for a fixed one).
KDL::Joint kdl_joint(const ChainJoint& j) {
  if (j.type == ChainJoint::Type::Fixed) return KDL::Joint(j.name, KDL::Joint::None);
  const KDL::Frame F = to_kdl(j.origin);
  const KDL::Vector a = F.M * KDL::Vector(j.axis.x(), j.axis.y(), j.axis.z());
  return KDL::Joint(j.name, F.p, a,
                    j.type == ChainJoint::Type::Prismatic ? KDL::Joint::TransAxis : KDL::Joint::RotAxis);
}

// Links below `link` reached by fixed joints only and not on the chain, with their offsets from it.
std::vector<std::pair<std::string, Eigen::Isometry3d>> fixed_descendants(const urdf::LinkConstSharedPtr& link,
                                                                         const std::vector<std::string>& chain) {
  std::vector<std::pair<std::string, Eigen::Isometry3d>> out;
  std::vector<std::pair<urdf::LinkConstSharedPtr, Eigen::Isometry3d>> stack{{link, Eigen::Isometry3d::Identity()}};
  while (!stack.empty()) {
    auto [l, T] = stack.back();
    stack.pop_back();
    for (const auto& child : l->child_links) {
      if (!child->parent_joint || child->parent_joint->type != urdf::Joint::FIXED) continue;
      if (std::find(chain.begin(), chain.end(), child->name) != chain.end()) continue;
      const Eigen::Isometry3d Tc = T * to_eigen(child->parent_joint->parent_to_joint_origin_transform);
      out.emplace_back(child->name, Tc);
      stack.emplace_back(child, Tc);
    }
  }
  return out;
}

// One <collision> element of a chain link.
CollisionGeometry link_collision(const urdf::Collision& c, const std::string& link, const std::string& base_dir,
                                 const std::string& src) {
  CollisionGeometry g;
  g.link = link;
  g.origin = to_eigen(c.origin);
  switch (c.geometry->type) {
    case urdf::Geometry::MESH: {
      const auto* mesh = static_cast<const urdf::Mesh*>(c.geometry.get());
      g.type = CollisionGeometry::Type::Mesh;
      g.mesh_path = resolve_mesh(mesh->filename, base_dir, src);
      g.scale = Eigen::Vector3d(mesh->scale.x, mesh->scale.y, mesh->scale.z);
      break;
    }
    case urdf::Geometry::BOX: {
      const auto* b = static_cast<const urdf::Box*>(c.geometry.get());
      g.type = CollisionGeometry::Type::Box;
      g.size = Eigen::Vector3d(b->dim.x, b->dim.y, b->dim.z);
      break;
    }
    case urdf::Geometry::CYLINDER: {
      const auto* cy = static_cast<const urdf::Cylinder*>(c.geometry.get());
      g.type = CollisionGeometry::Type::Cylinder;
      g.size = Eigen::Vector3d(cy->radius, cy->length, 0);
      break;
    }
    case urdf::Geometry::SPHERE: {
      const auto* sp = static_cast<const urdf::Sphere*>(c.geometry.get());
      g.type = CollisionGeometry::Type::Sphere;
      g.size = Eigen::Vector3d(sp->radius, 0, 0);
      break;
    }
  }
  return g;
}

}  // namespace

RobotModel RobotModel::from_urdf_string(const std::string& xml, const std::string& base, const std::string& tip,
                                        const std::string& base_dir) {
  const std::string src = "<urdf string>";
  urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(xml);
  if (!model) throw InputError(src + ": not a valid URDF (urdfdom could not parse it)");
  const std::vector<urdf::LinkConstSharedPtr> up = chain_links(*model, base, tip, src);

  RobotModel m;
  m.name_ = model->getName();
  auto kdl = std::make_shared<Kdl>();
  for (std::size_t i = 0; i < up.size(); ++i) {
    m.link_names_.push_back(up[i]->name);
    if (i == 0) continue;
    ChainJoint j = chain_joint(*up[i]->parent_joint, up[i - 1]->name, up[i]->name, src);
    if (j.type != ChainJoint::Type::Fixed) {
      j.q_index = static_cast<int>(m.joint_names_.size());
      m.joint_names_.push_back(j.name);
      m.limits_.push_back(joint_limits(*up[i]->parent_joint, j.type, src));
    }
    kdl->chain.addSegment(KDL::Segment(up[i]->name, kdl_joint(j), to_kdl(j.origin)));
    m.chain_joints_.push_back(j);
  }
  if (m.joint_names_.empty()) throw InputError(src + ": no movable joint between '" + base + "' and '" + tip + "'");

  // Frames: chain links, then links hanging off them by fixed joints only (e.g. tool0 below flange).
  for (std::size_t i = 0; i < m.link_names_.size(); ++i)
    m.frames_.push_back({m.link_names_[i], i, Eigen::Isometry3d::Identity()});
  for (std::size_t i = 0; i < up.size(); ++i)
    for (auto& [name, T] : fixed_descendants(up[i], m.link_names_)) m.frames_.push_back({name, i, T});

  for (const auto& l : up)  // collision geometry of every chain link
    for (const auto& c : l->collision_array)
      if (c && c->geometry) m.collision_.push_back(link_collision(*c, l->name, base_dir, src));
  m.kdl_ = kdl;
  return m;
}

void RobotModel::set_limits(const std::vector<JointLimits>& limits) {
  if (limits.size() != dof())
    throw InvalidArgument("set_limits: expected " + std::to_string(dof()) + " joints, got " +
                          std::to_string(limits.size()));
  for (std::size_t i = 0; i < limits.size(); ++i) {
    const auto& l = limits[i];
    if (std::isnan(l.lower) || std::isnan(l.upper) || !(l.lower <= l.upper))
      throw InvalidArgument("set_limits: joint " + joint_names_[i] + ": need lower <= upper");
    if (!(l.velocity > 0)) throw InvalidArgument("set_limits: joint " + joint_names_[i] + ": velocity must be > 0");
  }
  limits_ = limits;
}

std::vector<std::string> RobotModel::frame_names() const {
  std::vector<std::string> out;
  for (const auto& f : frames_) out.push_back(f.name);
  return out;
}

bool RobotModel::has_frame(const std::string& frame) const {
  return std::any_of(frames_.begin(), frames_.end(), [&](const FrameRef& f) { return f.name == frame; });
}

const RobotModel::FrameRef& RobotModel::frame_ref(const std::string& frame) const {
  if (frame.empty()) return frames_[link_names_.size() - 1];
  for (const auto& f : frames_)
    if (f.name == frame) return f;
  std::string known;
  for (const auto& f : frames_) known += (known.empty() ? "" : ", ") + f.name;
  throw InvalidArgument("unknown frame '" + frame + "' (known: " + known + ")");
}

std::vector<Eigen::Isometry3d> RobotModel::link_poses(const double* q) const {
  std::vector<Eigen::Isometry3d> out(link_names_.size());
  out[0] = Eigen::Isometry3d::Identity();
  for (std::size_t i = 0; i < chain_joints_.size(); ++i) {
    const ChainJoint& j = chain_joints_[i];
    out[i + 1] = out[i] * j.origin;
    if (j.q_index >= 0) out[i + 1] = out[i + 1] * joint_motion(j, q[j.q_index]);
  }
  return out;
}

Eigen::Isometry3d RobotModel::fk(const double* q, const std::string& frame) const {
  const FrameRef& f = frame_ref(frame);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (std::size_t i = 0; i < f.link_index; ++i) {
    const ChainJoint& j = chain_joints_[i];
    T = T * j.origin;
    if (j.q_index >= 0) T = T * joint_motion(j, q[j.q_index]);
  }
  return T * f.offset;
}

void RobotModel::link_poses_batch(const double* q, std::size_t n, double* out) const {
  const std::size_t L = link_names_.size();
  for (std::size_t k = 0; k < n; ++k) {
    const auto poses = link_poses(q + k * dof());
    for (std::size_t i = 0; i < L; ++i) store_pose(poses[i], out + (k * L + i) * 16);
  }
}

void RobotModel::fk_batch(const double* q, std::size_t n, const std::string& frame, double* out) const {
  const FrameRef& f = frame_ref(frame);
  for (std::size_t k = 0; k < n; ++k) {
    const double* qk = q + k * dof();
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (std::size_t i = 0; i < f.link_index; ++i) {
      const ChainJoint& j = chain_joints_[i];
      T = T * j.origin;
      if (j.q_index >= 0) T = T * joint_motion(j, qk[j.q_index]);
    }
    store_pose(T * f.offset, out + k * 16);
  }
}

}  // namespace hp6glue
