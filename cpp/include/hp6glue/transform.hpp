// Rigid transforms and named frame chains. Convention: T_a_b is the pose of frame b in frame a, so
// p_a = T_a_b * p_b and T_a_c = T_a_b * T_b_c. Batched buffers are row-major 4x4 (16 doubles each).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace hp6glue {

Eigen::Isometry3d make_transform(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);
Eigen::Isometry3d transform_from_matrix(const Eigen::Matrix4d& M);

/// out[i] = A[i or 0] * B[i or 0]; nA and nB are 1 or n (broadcast).
void compose_batch(const double* A, std::size_t nA, const double* B, std::size_t nB, double* out);
/// Rigid inverse: (R, t)^-1 = (R^T, -R^T t).
void invert_batch(const double* T, std::size_t n, double* out);
/// out[i] = T[i or 0] * p[i]; nT is 1 or n.
void apply_batch(const double* T, std::size_t nT, const double* p, std::size_t n, double* out);
/// Throws InvalidArgument("<what>[i]: ...") unless every T is finite, has bottom row (0, 0, 0, 1) and
/// an orthonormal, right-handed rotation block.
void check_transforms(const double* T, std::size_t n, const char* what);

/// A set of named frames joined by rigid transforms (a forest: no loops). get(a, b) composes the
/// chain between any two connected frames, e.g. the paper's T_E_S = T_E_R * T_R_F * T_F_S.
class FrameGraph {
 public:
  /// Adds or replaces the transform between two frames. Rejects an edge that would close a loop,
  /// since two chains between the same frames could disagree.
  void set(const std::string& a, const std::string& b, const Eigen::Isometry3d& T_a_b);
  /// T_a_b along the unique chain; throws InvalidArgument for an unknown frame or no chain.
  Eigen::Isometry3d get(const std::string& a, const std::string& b) const;
  /// Frames visited from a to b, both included.
  std::vector<std::string> path(const std::string& a, const std::string& b) const;
  bool has_frame(const std::string& name) const;
  std::vector<std::string> frames() const;
  bool remove(const std::string& a, const std::string& b);

 private:
  // Each edge stored once per direction: edges_[a][b] = T_a_b.
  std::map<std::string, std::map<std::string, Eigen::Isometry3d>> edges_;
  bool connected(const std::string& a, const std::string& b) const;
};

}  // namespace hp6glue
