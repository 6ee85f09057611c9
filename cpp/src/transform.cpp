// Rigid transforms (compose, invert, apply; batched) and the named frame graph.
#include "hp6glue/transform.hpp"

#include <cmath>
#include <deque>
#include <set>
#include <sstream>

#include "hp6glue/error.hpp"
#include "hp6glue/rotation.hpp"

namespace hp6glue {
namespace {

using RowMat4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;

inline Eigen::Isometry3d load(const double* p) {
  Eigen::Isometry3d T;
  T.matrix() = Eigen::Map<const RowMat4>(p);
  return T;
}
inline void store(const Eigen::Isometry3d& T, double* p) {
  Eigen::Map<RowMat4> M(p);
  M = T.matrix();
  M.row(3) << 0.0, 0.0, 0.0, 1.0;
}

std::string known_frames(const std::vector<std::string>& names) {
  std::ostringstream s;
  for (std::size_t i = 0; i < names.size(); ++i) s << (i ? ", " : "") << names[i];
  return s.str();
}

}  // namespace

Eigen::Isometry3d make_transform(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = t;
  return T;
}

Eigen::Isometry3d transform_from_matrix(const Eigen::Matrix4d& M) {
  Eigen::Isometry3d T;
  T.matrix() = M;
  return T;
}

void compose_batch(const double* A, std::size_t nA, const double* B, std::size_t nB, double* out) {
  const std::size_t n = std::max(nA, nB);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Isometry3d a = load(A + 16 * (nA == 1 ? 0 : i));
    const Eigen::Isometry3d b = load(B + 16 * (nB == 1 ? 0 : i));
    store(a * b, out + 16 * i);
  }
}

void invert_batch(const double* T, std::size_t n, double* out) {
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Isometry3d a = load(T + 16 * i);
    Eigen::Isometry3d inv = Eigen::Isometry3d::Identity();
    inv.linear() = a.linear().transpose();
    inv.translation() = -(a.linear().transpose() * a.translation());
    store(inv, out + 16 * i);
  }
}

void apply_batch(const double* T, std::size_t nT, const double* p, std::size_t n, double* out) {
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Map<const RowMat4> M(T + 16 * (nT == 1 ? 0 : i));
    const Eigen::Vector3d v(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
    Eigen::Map<Eigen::Vector3d>(out + 3 * i) = M.topLeftCorner<3, 3>() * v + M.topRightCorner<3, 1>();
  }
}

void check_transforms(const double* T, std::size_t n, const char* what) {
  check_finite(T, n, 16, what);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Map<const RowMat4> M(T + 16 * i);
    if (std::abs(M(3, 0)) > 1e-12 || std::abs(M(3, 1)) > 1e-12 || std::abs(M(3, 2)) > 1e-12 ||
        std::abs(M(3, 3) - 1.0) > 1e-12) {
      std::ostringstream msg;
      msg << what << "[" << i << "]: bottom row must be (0, 0, 0, 1)";
      throw InvalidArgument(msg.str());
    }
    const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
    const double err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (err > kOrthonormalTolerance || R.determinant() <= 0.0) {
      std::ostringstream msg;
      msg << what << "[" << i << "]: rotation block is not a rotation matrix (max |R^T R - I| = " << err
          << ", det = " << R.determinant() << ")";
      throw InvalidArgument(msg.str());
    }
  }
}

// ---- FrameGraph ----------------------------------------------------------------------------------

bool FrameGraph::has_frame(const std::string& name) const { return edges_.count(name) != 0; }

std::vector<std::string> FrameGraph::frames() const {
  std::vector<std::string> out;
  for (const auto& kv : edges_) out.push_back(kv.first);
  return out;
}

bool FrameGraph::connected(const std::string& a, const std::string& b) const {
  if (!has_frame(a) || !has_frame(b)) return false;
  std::set<std::string> seen{a};
  std::deque<std::string> todo{a};
  while (!todo.empty()) {
    const std::string f = todo.front();
    todo.pop_front();
    if (f == b) return true;
    for (const auto& kv : edges_.at(f))
      if (seen.insert(kv.first).second) todo.push_back(kv.first);
  }
  return false;
}

void FrameGraph::set(const std::string& a, const std::string& b, const Eigen::Isometry3d& T_a_b) {
  if (a.empty() || b.empty()) throw InvalidArgument("frame names must not be empty");
  if (a == b) throw InvalidArgument("a frame cannot be attached to itself ('" + a + "')");
  check_transforms(Eigen::Matrix<double, 4, 4, Eigen::RowMajor>(T_a_b.matrix()).data(), 1,
                   ("T_" + a + "_" + b).c_str());
  const bool direct = has_frame(a) && edges_.at(a).count(b);
  if (!direct && connected(a, b))
    throw InvalidArgument("frames '" + a + "' and '" + b +
                          "' are already connected through other frames; a second chain would form a loop");
  Eigen::Isometry3d inv = Eigen::Isometry3d::Identity();
  inv.linear() = T_a_b.linear().transpose();
  inv.translation() = -(T_a_b.linear().transpose() * T_a_b.translation());
  edges_[a][b] = T_a_b;
  edges_[b][a] = inv;
}

bool FrameGraph::remove(const std::string& a, const std::string& b) {
  if (!has_frame(a) || !edges_.at(a).count(b)) return false;
  edges_[a].erase(b);
  edges_[b].erase(a);
  if (edges_[a].empty()) edges_.erase(a);
  if (edges_[b].empty()) edges_.erase(b);
  return true;
}

std::vector<std::string> FrameGraph::path(const std::string& a, const std::string& b) const {
  for (const auto& f : {a, b})
    if (!has_frame(f)) throw InvalidArgument("unknown frame '" + f + "' (known: " + known_frames(frames()) + ")");
  std::map<std::string, std::string> parent{{a, a}};
  std::deque<std::string> todo{a};
  while (!todo.empty()) {
    const std::string f = todo.front();
    todo.pop_front();
    if (f == b) break;
    for (const auto& kv : edges_.at(f))
      if (parent.emplace(kv.first, f).second) todo.push_back(kv.first);
  }
  if (!parent.count(b)) throw InvalidArgument("no chain of transforms connects '" + a + "' and '" + b + "'");
  std::vector<std::string> out{b};
  while (out.back() != a) out.push_back(parent.at(out.back()));
  return {out.rbegin(), out.rend()};
}

Eigen::Isometry3d FrameGraph::get(const std::string& a, const std::string& b) const {
  const std::vector<std::string> p = path(a, b);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (std::size_t i = 0; i + 1 < p.size(); ++i) T = T * edges_.at(p[i]).at(p[i + 1]);
  return T;
}

}  // namespace hp6glue
