// Bindings of rotation.hpp: batched conversions over (N, ...) float64 arrays, GIL released.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "hp6glue/rotation.hpp"
#include "numpy_util.hpp"

namespace py = pybind11;
using hp6glue::py_util::batch_size;
using hp6glue::py_util::CArray;
using hp6glue::py_util::empty;

namespace {

using BatchFn = void (*)(const double*, std::size_t, double*);
using CheckFn = void (*)(const double*, std::size_t, const char*);

void check_angles(const double* a, std::size_t n, const char* what) { hp6glue::check_finite(a, n, 3, what); }

// One converter from (N, in...) to (N, out...), validating the input first; both run without the GIL.
template <BatchFn fn, CheckFn check>
CArray convert(const CArray& in, const std::vector<py::ssize_t>& in_tail, std::vector<py::ssize_t> out_shape,
               const char* name) {
  const std::size_t n = batch_size(in, in_tail, name);
  out_shape.insert(out_shape.begin(), static_cast<py::ssize_t>(n));
  CArray out = empty(out_shape);
  const double* src = in.data();
  double* dst = out.mutable_data();
  {
    py::gil_scoped_release release;
    check(src, n, name);
    fn(src, n, dst);
  }
  return out;
}

// m.def of one converter: fname(arg, name=arg) -> (N, out...), named `name` in its errors.
template <BatchFn fn, CheckFn check>
void def_convert(py::module_& m, const char* fname, const char* arg, std::vector<py::ssize_t> in_tail,
                 std::vector<py::ssize_t> out_tail, const char* doc) {
  m.def(
      fname,
      [in_tail, out_tail](const CArray& a, const std::string& name) {
        return convert<fn, check>(a, in_tail, out_tail, name.c_str());
      },
      py::arg(arg), py::arg("name") = arg, doc);
}

// A quaternion sequence copied, checked and changed in place by fn, without the GIL.
template <void (*fn)(double*, std::size_t)>
CArray quat_in_place(const CArray& q) {
  const std::size_t n = batch_size(q, {4}, "q");
  CArray out = empty({static_cast<py::ssize_t>(n), 4});
  const double* src = q.data();
  double* dst = out.mutable_data();
  {
    py::gil_scoped_release release;
    hp6glue::check_quaternions(src, n, "q");
    std::copy(src, src + 4 * n, dst);
    fn(dst, n);
  }
  return out;
}

}  // namespace

void bind_rotation(py::module_& m) {
  using namespace hp6glue;
  def_convert<zyx_to_matrix_batch, check_angles>(m, "zyx_to_matrix", "zyx", {3}, {3, 3},
                                                 "(N,3) radians (z, y, x), R = Rz Ry Rx -> (N,3,3)");
  def_convert<matrix_to_zyx_batch, check_rotation_matrices>(m, "matrix_to_zyx", "R", {3, 3}, {3},
                                                            "(N,3,3) -> (N,3) radians (z, y, x)");
  def_convert<xyz_fixed_to_matrix_batch, check_angles>(m, "xyz_fixed_to_matrix", "xyz", {3}, {3, 3},
                                                       "(N,3) radians (rx, ry, rz), R = Rz Ry Rx -> (N,3,3)");
  def_convert<matrix_to_xyz_fixed_batch, check_rotation_matrices>(m, "matrix_to_xyz_fixed", "R", {3, 3}, {3},
                                                                  "(N,3,3) -> (N,3) radians (rx, ry, rz)");
  def_convert<matrix_to_quat_batch, check_rotation_matrices>(m, "matrix_to_quat", "R", {3, 3}, {4},
                                                             "(N,3,3) -> (N,4) (w, x, y, z), w >= 0");
  def_convert<quat_to_matrix_batch, check_quaternions>(m, "quat_to_matrix", "q", {4}, {3, 3},
                                                       "(N,4) (w, x, y, z) -> (N,3,3)");
  def_convert<matrix_to_rotvec_batch, check_rotation_matrices>(m, "matrix_to_rotvec", "R", {3, 3}, {3},
                                                               "(N,3,3) -> (N,3) rotation vectors (rad)");
  def_convert<rotvec_to_matrix_batch, check_angles>(m, "rotvec_to_matrix", "rotvec", {3}, {3, 3},
                                                    "(N,3) rotation vectors (rad) -> (N,3,3)");
  def_convert<quat_to_rotvec_batch, check_quaternions>(m, "quat_to_rotvec", "q", {4}, {3},
                                                       "(N,4) -> (N,3) rotation vectors (rad)");
  def_convert<rotvec_to_quat_batch, check_angles>(m, "rotvec_to_quat", "rotvec", {3}, {4},
                                                  "(N,3) rotation vectors (rad) -> (N,4)");

  m.def("quat_canonicalize", &quat_in_place<quat_canonicalize_batch>, py::arg("q"),
        "(N,4) -> unit quaternions with w >= 0");
  m.def("quat_make_continuous", &quat_in_place<quat_make_continuous_batch>, py::arg("q"),
        "(N,4) -> unit quaternions, sign-continuous along the sequence");
  m.def(
      "quat_slerp",
      [](const CArray& q0, const CArray& q1, const CArray& t) {
        const std::size_t n = batch_size(q0, {4}, "q0");
        if (batch_size(q1, {4}, "q1") != n) throw py::value_error("q1: must have as many rows as q0");
        if (t.ndim() != 1 || static_cast<std::size_t>(t.shape(0)) != n)
          throw py::value_error("t: expected shape (N,) matching q0");
        CArray out = empty({static_cast<py::ssize_t>(n), 4});
        const double *a = q0.data(), *b = q1.data(), *pt = t.data();
        double* dst = out.mutable_data();
        {
          py::gil_scoped_release release;
          check_quaternions(a, n, "q0");
          check_quaternions(b, n, "q1");
          check_finite(pt, n, 1, "t");
          quat_slerp_batch(a, b, pt, n, dst);
        }
        return out;
      },
      py::arg("q0"), py::arg("q1"), py::arg("t"), "slerp of (N,4) pairs at (N,) parameters");
  m.def(
      "quat_average",
      [](const CArray& q, const CArray& w) {
        const std::size_t n = batch_size(q, {4}, "q");
        if (w.ndim() != 1 || static_cast<std::size_t>(w.shape(0)) != n)
          throw py::value_error("weights: expected shape (N,) matching q");
        const double *pq = q.data(), *pw = w.data();
        Eigen::Vector4d avg;
        {
          py::gil_scoped_release release;
          check_quaternions(pq, n, "q");
          avg = quat_average(pq, pw, n);
        }
        return avg;
      },
      py::arg("q"), py::arg("weights"), "weighted average rotation of (N,4) quaternions -> (4,)");
  m.def(
      "quat_multiply",
      [](const CArray& a, const CArray& b) {
        const std::size_t na = batch_size(a, {4}, "a");
        const std::size_t nb = batch_size(b, {4}, "b");
        if (na != nb && na != 1 && nb != 1) throw py::value_error("a, b: row counts must match or be 1");
        const std::size_t n = std::max(na, nb);
        CArray out = empty({static_cast<py::ssize_t>(n), 4});
        const double *pa = a.data(), *pb = b.data();
        double* po = out.mutable_data();
        {
          py::gil_scoped_release release;
          check_quaternions(pa, na, "a");
          check_quaternions(pb, nb, "b");
          for (std::size_t i = 0; i < n; ++i) {
            const double* x = pa + 4 * (na == 1 ? 0 : i);
            const double* y = pb + 4 * (nb == 1 ? 0 : i);
            const Eigen::Vector4d r = quat_multiply({x[0], x[1], x[2], x[3]}, {y[0], y[1], y[2], y[3]});
            for (int k = 0; k < 4; ++k) po[4 * i + k] = r[k];
          }
        }
        return out;
      },
      py::arg("a"), py::arg("b"), "Hamilton product of (N,4) quaternions (broadcast over 1 row)");
  m.def(
      "quat_angle_between",
      [](const CArray& a, const CArray& b) {
        const std::size_t n = batch_size(a, {4}, "a");
        if (batch_size(b, {4}, "b") != n) throw py::value_error("b: must have as many rows as a");
        CArray out = empty({static_cast<py::ssize_t>(n)});
        const double *pa = a.data(), *pb = b.data();
        double* po = out.mutable_data();
        {
          py::gil_scoped_release release;
          check_quaternions(pa, n, "a");
          check_quaternions(pb, n, "b");
          for (std::size_t i = 0; i < n; ++i) {
            const double* x = pa + 4 * i;
            const double* y = pb + 4 * i;
            po[i] = quat_angle_between({x[0], x[1], x[2], x[3]}, {y[0], y[1], y[2], y[3]});
          }
        }
        return out;
      },
      py::arg("a"), py::arg("b"), "rotation angle (rad) between rows of two (N,4) arrays -> (N,)");
  m.def(
      "check_rotation_matrices",
      [](const CArray& R, const std::string& name) {
        const std::size_t n = batch_size(R, {3, 3}, name.c_str());
        const double* p = R.data();
        py::gil_scoped_release release;
        check_rotation_matrices(p, n, name.c_str());
      },
      py::arg("R"), py::arg("name") = "R", "raise ValueError at the first non-rotation in (N,3,3)");
}
