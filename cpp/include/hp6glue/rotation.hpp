// Rotation conventions of the cell, in one place: Polhemus azimuth/elevation/roll, Motoman fixed-axis
// X-Y-Z (Rx, Ry, Rz), quaternions (w, x, y, z), rotation vectors and matrices; single and batched.
//
// Conventions (all angles in radians here; degrees exist only at file boundaries):
//  - Polhemus: R = Rz(az) * Ry(el) * Rx(roll), v_source = R * v_sensor (LIBERTY manual attitude matrix).
//  - Motoman:  R = Rz(rz) * Ry(ry) * Rx(rx), the fixed-axis X-Y-Z angles of an INFORM RECTAN position.
//    Both are the same matrix for (az, el, roll) = (rz, ry, rx): the conversion is a relabelling.
//  - Quaternions are (w, x, y, z), unit, canonical with w >= 0 unless a sequence is made continuous.
//  - Gimbal lock (cos(el) == 0 up to 1e-12): the canonical solution puts the whole rotation about the
//    vertical into az (rz) and returns roll (rx) = 0. The returned angles always reproduce the matrix.
//  - Angle ranges: az, roll in (-pi, pi], el in [-pi/2, pi/2].
//
// Batched functions take row-major arrays: n rotations of 3 angles (n*3), 4 quaternion components
// (n*4) or 9 matrix entries (n*9, row-major 3x3). They throw hp6glue::InvalidArgument naming the
// index of the first non-finite input or non-orthonormal matrix.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>

namespace hp6glue {

/// Tolerance on |R^T R - I| (max abs entry) and on | |q| - 1 | before an input is rejected.
inline constexpr double kOrthonormalTolerance = 1e-6;
/// cos(el) below which a Z-Y-X decomposition is treated as gimbal lock.
inline constexpr double kGimbalLockCos = 1e-12;

Eigen::Matrix3d zyx_to_matrix(double z, double y, double x);
/// Returns (z, y, x) with R = Rz(z) Ry(y) Rx(x).
Eigen::Vector3d matrix_to_zyx(const Eigen::Matrix3d& R);

inline Eigen::Matrix3d polhemus_to_matrix(double az, double el, double roll) { return zyx_to_matrix(az, el, roll); }
/// Returns (az, el, roll).
inline Eigen::Vector3d matrix_to_polhemus(const Eigen::Matrix3d& R) { return matrix_to_zyx(R); }

inline Eigen::Matrix3d motoman_to_matrix(double rx, double ry, double rz) { return zyx_to_matrix(rz, ry, rx); }
/// Returns (rx, ry, rz).
inline Eigen::Vector3d matrix_to_motoman(const Eigen::Matrix3d& R) {
  const Eigen::Vector3d zyx = matrix_to_zyx(R);
  return {zyx[2], zyx[1], zyx[0]};
}

/// Unit quaternion (w, x, y, z) with w >= 0 (Shepperd's method: accurate for every rotation).
Eigen::Vector4d matrix_to_quat(const Eigen::Matrix3d& R);
/// Rotation matrix of a quaternion (w, x, y, z); the quaternion is normalised first.
Eigen::Matrix3d quat_to_matrix(const Eigen::Vector4d& q);
/// Rotation vector (axis * angle, angle in [0, pi]).
Eigen::Vector3d matrix_to_rotvec(const Eigen::Matrix3d& R);
Eigen::Matrix3d rotvec_to_matrix(const Eigen::Vector3d& v);
Eigen::Vector3d quat_to_rotvec(const Eigen::Vector4d& q);
Eigen::Vector4d rotvec_to_quat(const Eigen::Vector3d& v);

/// Spherical linear interpolation along the shorter arc, t in [0, 1].
Eigen::Vector4d quat_slerp(const Eigen::Vector4d& q0, const Eigen::Vector4d& q1, double t);
/// Hamilton product a * b, both (w, x, y, z).
Eigen::Vector4d quat_multiply(const Eigen::Vector4d& a, const Eigen::Vector4d& b);
/// Angle (rad, [0, pi]) of the rotation taking a to b.
double quat_angle_between(const Eigen::Vector4d& a, const Eigen::Vector4d& b);

// ---- batched (row-major buffers; n items) -------------------------------------------------------
void zyx_to_matrix_batch(const double* zyx, std::size_t n, double* R);
void matrix_to_zyx_batch(const double* R, std::size_t n, double* zyx);
/// Same as the zyx batch, with angles stored (x, y, z) per row: Motoman (rx, ry, rz).
void xyz_fixed_to_matrix_batch(const double* xyz, std::size_t n, double* R);
void matrix_to_xyz_fixed_batch(const double* R, std::size_t n, double* xyz);
void matrix_to_quat_batch(const double* R, std::size_t n, double* q);
void quat_to_matrix_batch(const double* q, std::size_t n, double* R);
void matrix_to_rotvec_batch(const double* R, std::size_t n, double* v);
void rotvec_to_matrix_batch(const double* v, std::size_t n, double* R);
void quat_to_rotvec_batch(const double* q, std::size_t n, double* v);
void rotvec_to_quat_batch(const double* v, std::size_t n, double* q);

/// Normalises each quaternion and flips it to w >= 0 (in place).
void quat_canonicalize_batch(double* q, std::size_t n);
/// Normalises and flips signs so that consecutive quaternions have a non-negative dot product.
void quat_make_continuous_batch(double* q, std::size_t n);
/// Slerp of pairs: out[i] = slerp(q0[i], q1[i], t[i]).
void quat_slerp_batch(const double* q0, const double* q1, const double* t, std::size_t n, double* out);
/// Weighted average rotation (Markley et al. 2007: dominant eigenvector of sum w_i q_i q_i^T).
/// Weights must be >= 0 with a positive sum. Result has w >= 0.
Eigen::Vector4d quat_average(const double* q, const double* weights, std::size_t n);

// ---- validation: throw InvalidArgument("<what>[i]: ...") at the first bad item -------------------
void check_finite(const double* data, std::size_t n, std::size_t stride, const char* what);
void check_rotation_matrices(const double* R, std::size_t n, const char* what);
void check_quaternions(const double* q, std::size_t n, const char* what);

}  // namespace hp6glue
