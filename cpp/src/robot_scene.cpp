// RobotScene (robot_scene.hpp): a robot's links on FK frames in a collision scene, batched checks and
// distances, swept-volume bounds and motion checks that cannot step over a contact.
#include "hp6glue/robot_scene.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include "hp6glue/error.hpp"
#include "hp6glue/mesh.hpp"

namespace hp6glue {

RobotScene::RobotScene(ChainKinematics chain, const std::vector<double>& q_ref) : chain_(std::move(chain)) {
  const std::size_t L = chain_.link_names.size(), J = chain_.dof;
  if (!chain_.link_poses) throw InvalidArgument("RobotScene: no link pose function");
  if (q_ref.size() != J) throw InvalidArgument("RobotScene: q_ref must have one value per joint");
  for (const auto& name : chain_.link_names) scene_.add_frame(name);

  // Which links each joint moves, and a point on its axis, from small moves about q_ref.
  std::vector<Eigen::Isometry3d> P0(L), P1(L);
  chain_.link_poses(q_ref.data(), P0.data());
  level_.assign(L, 0);
  last_joint_.assign(L, -1);
  first_link_of_joint_.assign(J, -1);
  axis_point_.assign(J, Eigen::Vector3d::Zero());
  axis_dir_.assign(J, Eigen::Vector3d::UnitZ());
  std::vector<Eigen::Vector3d> o_base(J);
  const double step = 0.3;
  for (std::size_t j = 0; j < J; ++j) {
    std::vector<double> q = q_ref;
    q[j] += step;
    chain_.link_poses(q.data(), P1.data());
    for (std::size_t k = 0; k < L; ++k) {
      if ((P1[k].matrix() - P0[k].matrix()).cwiseAbs().maxCoeff() < 1e-12) continue;
      ++level_[k];
      last_joint_[k] = static_cast<int>(j);
      if (first_link_of_joint_[j] < 0) first_link_of_joint_[j] = static_cast<int>(k);
    }
    const int c = first_link_of_joint_[j];
    if (c < 0) throw InvalidArgument("RobotScene: joint " + std::to_string(j + 1) + " moves no link");
    // The link's motion M = P1 P0^-1 is a rotation about the joint axis: t = (I - R) o for o on it.
    const Eigen::Isometry3d M = P1[c] * P0[c].inverse();
    const double angle = Eigen::AngleAxisd(M.linear()).angle();
    if (std::abs(angle - step) > 1e-6)
      throw InvalidArgument("RobotScene: joint " + std::to_string(j + 1) +
                            " is not revolute (the motion check bounds revolute joints only)");
    const Eigen::Matrix3d A = Eigen::Matrix3d::Identity() - M.linear();
    const Eigen::Vector3d p0 = P0[c].translation();
    // Point on the axis nearest the link origin (A has rank 2; the minimum-norm correction).
    const Eigen::Vector3d o = p0 + A.completeOrthogonalDecomposition().solve(M.translation() - A * p0);
    o_base[j] = o;
    axis_point_[j] = P0[c].inverse() * o;
    axis_dir_[j] = P0[c].linear().transpose() * Eigen::AngleAxisd(M.linear()).axis();
  }
  base_pose_ = P0;
  axis_gap_.assign(J, 0.0);
  for (std::size_t j = 0; j + 1 < J; ++j) axis_gap_[j] = (o_base[j + 1] - o_base[j]).norm();
}

RobotScene RobotScene::from_model(const RobotModel& model, std::vector<double> q_ref, const MeshLoader& load) {
  auto shared = std::make_shared<const RobotModel>(model);
  ChainKinematics chain;
  chain.dof = shared->dof();
  chain.link_names = shared->link_names();
  chain.link_poses = [shared](const double* q, Eigen::Isometry3d* out) {
    const auto P = shared->link_poses(q);
    std::copy(P.begin(), P.end(), out);
  };
  if (q_ref.empty())
    for (const auto& l : shared->limits()) q_ref.push_back(0.5 * (l.lower + l.upper));
  RobotScene r(std::move(chain), q_ref);
  std::map<std::string, int> count;
  for (const auto& g : shared->collision_geometry()) {
    const int i = count[g.link]++;
    const std::string name = i == 0 ? g.link : g.link + "#" + std::to_string(i);
    Shape shape;
    switch (g.type) {
      case CollisionGeometry::Type::Mesh:
        shape = Shape::from_mesh(load ? load(g.mesh_path, g.scale) : load_mesh(g.mesh_path, g.scale));
        break;
      case CollisionGeometry::Type::Box:
        shape = Shape::box(g.size);
        break;
      case CollisionGeometry::Type::Cylinder:
        shape = Shape::cylinder(g.size.x(), g.size.y());
        break;
      case CollisionGeometry::Type::Sphere:
        shape = Shape::sphere(g.size.x());
        break;
    }
    r.add_link_body(g.link, name, shape, g.origin);
  }
  return r;
}

int RobotScene::link_frame(const std::string& link) const {
  for (std::size_t k = 0; k < chain_.link_names.size(); ++k)
    if (chain_.link_names[k] == link) return static_cast<int>(k) + 1;
  throw InvalidArgument("unknown link '" + link + "'");
}

int RobotScene::add_link_body(const std::string& link, const std::string& name, const Shape& shape,
                              const Eigen::Isometry3d& T_link_body) {
  const int f = link_frame(link);
  if (level_[f - 1] > 0) return scene_.add_body(name, f, shape, T_link_body);
  // No joint moves this link (the robot base): it is part of the fixed scene, so it is never
  // checked against the environment it stands on, only against the moving links.
  const int body = scene_.add_body(name, 0, shape, base_pose_[f - 1] * T_link_body);
  fixed_link_bodies_[body] = f - 1;
  return body;
}

void RobotScene::allow_adjacent() {
  const int nb = static_cast<int>(scene_.num_bodies());
  auto link_of = [&](int body) -> int {
    const int f = scene_.body_frame(body);
    if (f > 0) return f - 1;
    auto it = fixed_link_bodies_.find(body);
    return it == fixed_link_bodies_.end() ? -1 : it->second;
  };
  for (int a = 0; a < nb; ++a) {
    for (int b = a + 1; b < nb; ++b) {
      const int ka = link_of(a), kb = link_of(b);
      if (ka < 0 || kb < 0) continue;  // environment bodies are never adjacent to a link
      const int la = level_[ka], lb = level_[kb];
      bool adjacent = la == lb;  // the same joints move both: rigidly connected
      if (std::abs(la - lb) == 1) {
        // Parent and child across one joint, where the child is the link that joint carries
        // directly: a tool on the flange (rigid with link 6) is not adjacent to link 5.
        const int child = la > lb ? ka : kb;
        adjacent = child == first_link_of_joint_[last_joint_[child]];
      }
      if (adjacent) scene_.allow(a, b);
    }
  }
}

void RobotScene::poses(const double* q, std::vector<Eigen::Isometry3d>& link) const {
  link.resize(chain_.link_names.size());
  for (std::size_t j = 0; j < chain_.dof; ++j)
    if (!std::isfinite(q[j])) throw InvalidArgument("joint values must be finite");
  chain_.link_poses(q, link.data());
}

void RobotScene::check(const double* q, std::size_t n, CheckResult* out) const {
  std::vector<Eigen::Isometry3d> link;
  for (std::size_t i = 0; i < n; ++i) {
    poses(q + i * chain_.dof, link);
    out[i] = scene_.check(link.data());
  }
}

void RobotScene::distance(const double* q, std::size_t n, DistanceResult* out, int a, int b) const {
  std::vector<Eigen::Isometry3d> link;
  for (std::size_t i = 0; i < n; ++i) {
    poses(q + i * chain_.dof, link);
    out[i] = scene_.distance(link.data(), a, b);
  }
}

std::vector<double> RobotScene::radii(int body) const {
  std::vector<double> r(chain_.dof, 0.0);
  const int f = scene_.body_frame(body);
  if (f == 0) return r;
  const int k = f - 1;
  const int J = last_joint_[k];
  if (J < 0) return r;  // on a link no joint moves (the base)
  // |p - o_j| <= |p - o_J| + sum_{i=j}^{J-1} |o_{i+1} - o_i| for every configuration: o_J is fixed
  // in the body's link and consecutive axis points are fixed in the link between them.
  const int c = first_link_of_joint_[J];
  // axis_point_[J] is in link c's frame; link k is rigid with link c, so express it in link k's frame
  // through the reference poses: both are rigid, any configuration gives the same relative pose.
  std::vector<double> q0(chain_.dof, 0.0);
  std::vector<Eigen::Isometry3d> P(chain_.link_names.size());
  chain_.link_poses(q0.data(), P.data());
  const Eigen::Vector3d o_k = P[k].inverse() * (P[c] * axis_point_[J]);
  double acc = scene_.body_radius_about(body, o_k);
  r[J] = acc;
  for (int j = J - 1; j >= 0; --j) {
    acc += axis_gap_[j];
    r[j] = acc;
  }
  return r;
}

double RobotScene::swept_bound(int body, const double* dq) const {
  const auto r = radii(body);
  double s = 0.0;
  for (std::size_t j = 0; j < chain_.dof; ++j) s += std::abs(dq[j]) * r[j];
  return s;
}

std::vector<RobotScene::SweepBody> RobotScene::sweep_bodies() const {
  std::vector<SweepBody> out;
  for (int b = 0; b < static_cast<int>(scene_.num_bodies()); ++b) {
    const int f = scene_.body_frame(b);
    if (f == 0 || last_joint_[f - 1] < 0) continue;
    const auto [centre, radius] = scene_.bounding_sphere(b);
    out.push_back({f - 1, centre, radius, radii(b)});
  }
  return out;
}

// While the joints move linearly, a point p of the body moves at most sum_j |dq_j| * max_t d_j(t),
// d_j = distance of p from axis j. d_j(0) <= (distance of the bounding sphere's centre from axis j
// at q_a) + radius; it changes only through the joints after j (rotation about axis j keeps it),
// by at most their own swept bound sum_{i>j} |dq_i| r_i. Each term also stays below r_j.
double RobotScene::segment_bound(const SweepBody& b, const std::vector<Eigen::Isometry3d>& P_a,
                                 const double* dq) const {
  const int J = last_joint_[b.link];
  const Eigen::Vector3d c = P_a[b.link] * b.centre;
  double total = 0.0, after = 0.0;
  for (int j = J; j >= 0; --j) {
    const Eigen::Isometry3d& L = P_a[first_link_of_joint_[j]];
    const Eigen::Vector3d o = L * axis_point_[j];
    const Eigen::Vector3d u = L.linear() * axis_dir_[j];
    const double d0 = (c - o).cross(u).norm() + b.radius;
    const double aj = std::abs(dq[j]);
    total += aj * std::min(b.r[j], d0 + after);
    after += aj * b.r[j];
  }
  return total;
}

double RobotScene::swept_bound(int body, const double* q_a, const double* q_b) const {
  const int f = scene_.body_frame(body);
  if (f == 0 || last_joint_[f - 1] < 0) return 0.0;
  const auto [centre, radius] = scene_.bounding_sphere(body);
  const SweepBody b{f - 1, centre, radius, radii(body)};
  std::vector<Eigen::Isometry3d> P;
  poses(q_a, P);
  std::vector<double> dq(chain_.dof);
  for (std::size_t j = 0; j < chain_.dof; ++j) dq[j] = q_b[j] - q_a[j];
  return segment_bound(b, P, dq.data());
}

// size: check_motion is the segment loop with its refinement of the first contact; 83 lines, kept whole.
MotionResult RobotScene::check_motion(const double* q, std::size_t n, double max_step, bool first_only,
                                      std::vector<MotionResult>* per_segment) const {
  if (!(std::isfinite(max_step) && max_step > 0.0)) throw InvalidArgument("max_step must be finite and > 0");
  // Bounded work: no finer step than 1 um, no segment of more than 1e7 states.
  if (max_step < 1e-6) throw InvalidArgument("max_step must be >= 1e-6 m");
  constexpr double kMaxStatesPerSegment = 1e7;
  const std::size_t J = chain_.dof;
  // The bound of a segment is the largest over the moving bodies.
  const std::vector<SweepBody> sweep = sweep_bodies();
  std::vector<Eigen::Isometry3d> link, P_a;
  std::vector<double> dq(J);
  std::vector<double> qs(J);
  MotionResult first;
  if (per_segment) per_segment->assign(n > 0 ? n - 1 : 0, MotionResult{});
  auto state = [&](std::size_t seg, double t) {
    const double* a = q + seg * J;
    const double* b = a + J;
    for (std::size_t j = 0; j < J; ++j) qs[j] = a[j] + t * (b[j] - a[j]);
    poses(qs.data(), link);
    ++first.states_checked;
    return scene_.check(link.data());
  };
  if (n == 0) return first;
  if (n == 1) {
    poses(q, link);
    ++first.states_checked;
    first.contact = scene_.check(link.data());
    first.collision = first.contact.collision;
    first.fraction = first.collision ? 0.0 : first.fraction;
    return first;
  }
  bool previous_end_checked = false;
  for (std::size_t seg = 0; seg + 1 < n; ++seg) {
    const double* a = q + seg * J;
    const double* b = a + J;
    for (std::size_t j = 0; j < J; ++j) dq[j] = b[j] - a[j];
    poses(a, P_a);
    double bound = 0.0;
    for (const auto& sb : sweep) bound = std::max(bound, segment_bound(sb, P_a, dq.data()));
    if (!(bound / max_step <= kMaxStatesPerSegment))
      throw InvalidArgument("check_motion: segment " + std::to_string(seg) + " moves a point " + std::to_string(bound) +
                            " m, more than 1e7 states of max_step");
    const auto steps = static_cast<std::size_t>(std::max(1.0, std::ceil(bound / max_step)));
    MotionResult seg_result;
    seg_result.segment = seg;
    // State 0 of a segment is the previous segment's end, already checked when that one was clear.
    for (std::size_t k = previous_end_checked ? 1 : 0; k <= steps; ++k) {
      const double t = static_cast<double>(k) / static_cast<double>(steps);
      CheckResult c = state(seg, t);
      if (!c.collision) continue;
      // Bisect between the last clear state and this one down to max_step / 64 of motion.
      double lo = k == 0 ? 0.0 : static_cast<double>(k - 1) / static_cast<double>(steps), hi = t;
      if (k > 0) {
        const double tol = 1.0 / (64.0 * static_cast<double>(steps));
        while (hi - lo > tol) {
          const double mid = 0.5 * (lo + hi);
          CheckResult cm = state(seg, mid);
          if (cm.collision) {
            hi = mid;
            c = cm;
          } else {
            lo = mid;
          }
        }
      }
      seg_result.collision = true;
      seg_result.fraction = hi;
      seg_result.contact = c;
      break;
    }
    previous_end_checked = !seg_result.collision;
    if (per_segment) {
      seg_result.states_checked = first.states_checked;
      (*per_segment)[seg] = seg_result;
    }
    if (seg_result.collision && !first.collision) {
      const std::size_t count = first.states_checked;
      first = seg_result;
      first.states_checked = count;
      if (first_only) return first;
    }
  }
  return first;
}

}  // namespace hp6glue
