// Rotation conventions: Euler sets, quaternions, rotation vectors (see rotation.hpp for the rules).
#include "hp6glue/rotation.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <sstream>

#include "hp6glue/error.hpp"

namespace hp6glue {
namespace {

constexpr double kPi = 3.14159265358979323846;

// atan2 gives -pi for (-0.0, negative); the documented range is (-pi, pi].
inline double wrap_pi(double a) { return a <= -kPi ? a + 2.0 * kPi : a; }

inline Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> mat_in(const double* p) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(p);
}
inline Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> mat_out(double* p) {
  return Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(p);
}
inline Eigen::Vector4d vec4(const double* p) { return {p[0], p[1], p[2], p[3]}; }
inline void store4(const Eigen::Vector4d& v, double* p) {
  p[0] = v[0];
  p[1] = v[1];
  p[2] = v[2];
  p[3] = v[3];
}

}  // namespace

Eigen::Matrix3d zyx_to_matrix(double z, double y, double x) {
  const double cz = std::cos(z), sz = std::sin(z);
  const double cy = std::cos(y), sy = std::sin(y);
  const double cx = std::cos(x), sx = std::sin(x);
  Eigen::Matrix3d R;
  R << cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx,  //
      sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx,   //
      -sy, cy * sx, cy * cx;
  return R;
}

Eigen::Vector3d matrix_to_zyx(const Eigen::Matrix3d& R) {
  // z from the first column; at gimbal lock the first column is (0, 0, -+1) and the canonical choice
  // x = 0 puts the rotation about the vertical into z, read from the second column.
  const double cos_y = std::hypot(R(0, 0), R(1, 0));
  const double z = cos_y > kGimbalLockCos ? std::atan2(R(1, 0), R(0, 0)) : std::atan2(-R(0, 1), R(1, 1));
  // De-rotate by z: M = Rz(-z) R = Ry(y) Rx(x). Reading y and x from M (not from R directly) keeps the
  // three angles consistent, so they reproduce R to rounding even when z is ill-conditioned near lock.
  const double cz = std::cos(z), sz = std::sin(z);
  const double m00 = cz * R(0, 0) + sz * R(1, 0);
  const double m11 = -sz * R(0, 1) + cz * R(1, 1);
  const double m12 = -sz * R(0, 2) + cz * R(1, 2);
  const double y = std::atan2(-R(2, 0), m00);
  const double x = std::atan2(-m12, m11);
  return {wrap_pi(z), y, wrap_pi(x)};
}

Eigen::Vector4d matrix_to_quat(const Eigen::Matrix3d& R) {
  // Shepperd's method: take the largest of w, x, y, z from the diagonal, the rest from off-diagonals.
  const double t = R.trace();
  Eigen::Vector4d q;
  if (t >= R(0, 0) && t >= R(1, 1) && t >= R(2, 2)) {
    const double r = std::sqrt(1.0 + t);
    const double s = 0.5 / r;
    q << 0.5 * r, (R(2, 1) - R(1, 2)) * s, (R(0, 2) - R(2, 0)) * s, (R(1, 0) - R(0, 1)) * s;
  } else if (R(0, 0) >= R(1, 1) && R(0, 0) >= R(2, 2)) {
    const double r = std::sqrt(1.0 + R(0, 0) - R(1, 1) - R(2, 2));
    const double s = 0.5 / r;
    q << (R(2, 1) - R(1, 2)) * s, 0.5 * r, (R(0, 1) + R(1, 0)) * s, (R(0, 2) + R(2, 0)) * s;
  } else if (R(1, 1) >= R(2, 2)) {
    const double r = std::sqrt(1.0 - R(0, 0) + R(1, 1) - R(2, 2));
    const double s = 0.5 / r;
    q << (R(0, 2) - R(2, 0)) * s, (R(0, 1) + R(1, 0)) * s, 0.5 * r, (R(1, 2) + R(2, 1)) * s;
  } else {
    const double r = std::sqrt(1.0 - R(0, 0) - R(1, 1) + R(2, 2));
    const double s = 0.5 / r;
    q << (R(1, 0) - R(0, 1)) * s, (R(0, 2) + R(2, 0)) * s, (R(1, 2) + R(2, 1)) * s, 0.5 * r;
  }
  q.normalize();
  if (q[0] < 0.0) q = -q;
  return q;
}

Eigen::Matrix3d quat_to_matrix(const Eigen::Vector4d& q_in) {
  const Eigen::Vector4d q = q_in.normalized();
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  Eigen::Matrix3d R;
  R << 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),  //
      2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),   //
      2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y);
  return R;
}

Eigen::Vector3d quat_to_rotvec(const Eigen::Vector4d& q_in) {
  Eigen::Vector4d q = q_in.normalized();
  if (q[0] < 0.0) q = -q;
  const Eigen::Vector3d v = q.tail<3>();
  const double n = v.norm();
  const double w = q[0];
  double scale;
  if (n < 1e-6 && w > 0.5) {
    const double r = n / w;  // series of 2 atan(r) / n: exact to far below 1e-16 for r < 1e-6
    scale = 2.0 / w * (1.0 - r * r / 3.0);
  } else {
    scale = 2.0 * std::atan2(n, w) / n;
  }
  return v * scale;
}

Eigen::Vector4d rotvec_to_quat(const Eigen::Vector3d& v) {
  const double angle = v.norm();
  double s;  // sin(angle / 2) / angle
  if (angle < 1e-4) {
    const double a2 = angle * angle;
    s = 0.5 - a2 / 48.0 + a2 * a2 / 3840.0;
  } else {
    s = std::sin(0.5 * angle) / angle;
  }
  Eigen::Vector4d q(std::cos(0.5 * angle), v[0] * s, v[1] * s, v[2] * s);
  if (q[0] < 0.0) q = -q;
  return q;
}

Eigen::Vector3d matrix_to_rotvec(const Eigen::Matrix3d& R) { return quat_to_rotvec(matrix_to_quat(R)); }
Eigen::Matrix3d rotvec_to_matrix(const Eigen::Vector3d& v) { return quat_to_matrix(rotvec_to_quat(v)); }

Eigen::Vector4d quat_multiply(const Eigen::Vector4d& a, const Eigen::Vector4d& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3], a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1], a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}

double quat_angle_between(const Eigen::Vector4d& a_in, const Eigen::Vector4d& b_in) {
  const Eigen::Vector4d a = a_in.normalized();
  Eigen::Vector4d b = b_in.normalized();
  if (a.dot(b) < 0.0) b = -b;
  // 4 * atan2(|a-b|, |a+b|) is the rotation angle, accurate for tiny and for large angles alike.
  return 4.0 * std::atan2((a - b).norm(), (a + b).norm());
}

Eigen::Vector4d quat_slerp(const Eigen::Vector4d& q0_in, const Eigen::Vector4d& q1_in, double t) {
  const Eigen::Vector4d q0 = q0_in.normalized();
  Eigen::Vector4d q1 = q1_in.normalized();
  if (q0.dot(q1) < 0.0) q1 = -q1;
  const double half = 2.0 * std::atan2((q1 - q0).norm(), (q1 + q0).norm());  // angle between vectors
  const double s = std::sin(half);
  Eigen::Vector4d out;
  if (s < 1e-12) {
    out = ((1.0 - t) * q0 + t * q1).normalized();
  } else {
    out = (std::sin((1.0 - t) * half) * q0 + std::sin(t * half) * q1) / s;
    out.normalize();
  }
  return out;
}

// ---- batched -------------------------------------------------------------------------------------

void zyx_to_matrix_batch(const double* zyx, std::size_t n, double* R) {
  for (std::size_t i = 0; i < n; ++i) mat_out(R + 9 * i) = zyx_to_matrix(zyx[3 * i], zyx[3 * i + 1], zyx[3 * i + 2]);
}

namespace {
// The (z, y, x) Euler angles of each matrix, in that order or reversed (the fixed-axis x, y, z angles).
void matrix_angles_batch(const double* R, std::size_t n, double* out, bool reversed) {
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d a = matrix_to_zyx(mat_in(R + 9 * i));
    for (int k = 0; k < 3; ++k) out[3 * i + k] = a[reversed ? 2 - k : k];
  }
}
}  // namespace

void matrix_to_zyx_batch(const double* R, std::size_t n, double* zyx) { matrix_angles_batch(R, n, zyx, false); }

void xyz_fixed_to_matrix_batch(const double* xyz, std::size_t n, double* R) {
  for (std::size_t i = 0; i < n; ++i) mat_out(R + 9 * i) = zyx_to_matrix(xyz[3 * i + 2], xyz[3 * i + 1], xyz[3 * i]);
}

void matrix_to_xyz_fixed_batch(const double* R, std::size_t n, double* xyz) { matrix_angles_batch(R, n, xyz, true); }

void matrix_to_quat_batch(const double* R, std::size_t n, double* q) {
  for (std::size_t i = 0; i < n; ++i) store4(matrix_to_quat(mat_in(R + 9 * i)), q + 4 * i);
}

void quat_to_matrix_batch(const double* q, std::size_t n, double* R) {
  for (std::size_t i = 0; i < n; ++i) mat_out(R + 9 * i) = quat_to_matrix(vec4(q + 4 * i));
}

void matrix_to_rotvec_batch(const double* R, std::size_t n, double* v) {
  for (std::size_t i = 0; i < n; ++i) Eigen::Map<Eigen::Vector3d>(v + 3 * i) = matrix_to_rotvec(mat_in(R + 9 * i));
}

void rotvec_to_matrix_batch(const double* v, std::size_t n, double* R) {
  for (std::size_t i = 0; i < n; ++i)
    mat_out(R + 9 * i) = rotvec_to_matrix(Eigen::Map<const Eigen::Vector3d>(v + 3 * i));
}

void quat_to_rotvec_batch(const double* q, std::size_t n, double* v) {
  for (std::size_t i = 0; i < n; ++i) Eigen::Map<Eigen::Vector3d>(v + 3 * i) = quat_to_rotvec(vec4(q + 4 * i));
}

void rotvec_to_quat_batch(const double* v, std::size_t n, double* q) {
  for (std::size_t i = 0; i < n; ++i) store4(rotvec_to_quat(Eigen::Map<const Eigen::Vector3d>(v + 3 * i)), q + 4 * i);
}

void quat_canonicalize_batch(double* q, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector4d v = vec4(q + 4 * i).normalized();
    if (v[0] < 0.0) v = -v;
    store4(v, q + 4 * i);
  }
}

void quat_make_continuous_batch(double* q, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector4d v = vec4(q + 4 * i).normalized();
    if (i > 0 && v.dot(vec4(q + 4 * (i - 1))) < 0.0) v = -v;
    store4(v, q + 4 * i);
  }
}

void quat_slerp_batch(const double* q0, const double* q1, const double* t, std::size_t n, double* out) {
  for (std::size_t i = 0; i < n; ++i) store4(quat_slerp(vec4(q0 + 4 * i), vec4(q1 + 4 * i), t[i]), out + 4 * i);
}

Eigen::Vector4d quat_average(const double* q, const double* weights, std::size_t n) {
  if (n == 0) throw InvalidArgument("quat_average: no quaternions");
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  double total = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double w = weights ? weights[i] : 1.0;
    if (!(w >= 0.0) || !std::isfinite(w)) {
      std::ostringstream msg;
      msg << "weights[" << i << "]: must be finite and >= 0, got " << w;
      throw InvalidArgument(msg.str());
    }
    const Eigen::Vector4d v = vec4(q + 4 * i).normalized();
    M.noalias() += w * v * v.transpose();
    total += w;
  }
  if (!(total > 0.0)) throw InvalidArgument("weights: the sum must be positive");
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(M);
  Eigen::Vector4d avg = solver.eigenvectors().col(3).normalized();  // eigenvalues ascend
  if (avg[0] < 0.0) avg = -avg;
  return avg;
}

// ---- validation ----------------------------------------------------------------------------------

void check_finite(const double* data, std::size_t n, std::size_t stride, const char* what) {
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t k = 0; k < stride; ++k)
      if (!std::isfinite(data[i * stride + k])) {
        std::ostringstream msg;
        msg << what << "[" << i << "]: not finite (" << data[i * stride + k] << ")";
        throw InvalidArgument(msg.str());
      }
}

void check_rotation_matrices(const double* R, std::size_t n, const char* what) {
  check_finite(R, n, 9, what);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Matrix3d M = mat_in(R + 9 * i);
    const double err = (M.transpose() * M - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (err > kOrthonormalTolerance || M.determinant() <= 0.0) {
      std::ostringstream msg;
      msg << what << "[" << i << "]: not a rotation matrix (max |R^T R - I| = " << err << ", det = " << M.determinant()
          << ")";
      throw InvalidArgument(msg.str());
    }
  }
}

void check_quaternions(const double* q, std::size_t n, const char* what) {
  check_finite(q, n, 4, what);
  for (std::size_t i = 0; i < n; ++i)
    if (vec4(q + 4 * i).norm() < 1e-9) {
      std::ostringstream msg;
      msg << what << "[" << i << "]: zero quaternion";
      throw InvalidArgument(msg.str());
    }
}

}  // namespace hp6glue
