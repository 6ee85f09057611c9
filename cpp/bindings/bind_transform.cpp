// Bindings of transform.hpp: batched compose / invert / apply over (N,4,4) arrays and FrameGraph.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "hp6glue/rotation.hpp"
#include "hp6glue/transform.hpp"
#include "numpy_util.hpp"

namespace py = pybind11;
using hp6glue::py_util::batch_size;
using hp6glue::py_util::CArray;
using hp6glue::py_util::empty;

void bind_transform(py::module_& m) {
  using namespace hp6glue;
  m.def(
      "transform_compose",
      [](const CArray& A, const CArray& B) {
        const std::size_t na = batch_size(A, {4, 4}, "A");
        const std::size_t nb = batch_size(B, {4, 4}, "B");
        if (na != nb && na != 1 && nb != 1) throw py::value_error("A, B: row counts must match or be 1");
        const std::size_t n = std::max(na, nb);
        CArray out = empty({static_cast<py::ssize_t>(n), 4, 4});
        const double *pa = A.data(), *pb = B.data();
        double* po = out.mutable_data();
        {
          py::gil_scoped_release release;
          check_transforms(pa, na, "A");
          check_transforms(pb, nb, "B");
          compose_batch(pa, na, pb, nb, po);
        }
        return out;
      },
      py::arg("A"), py::arg("B"), "A @ B for (N,4,4) rigid transforms (broadcast over 1 row)");
  m.def(
      "transform_invert",
      [](const CArray& T) {
        const std::size_t n = batch_size(T, {4, 4}, "T");
        CArray out = empty({static_cast<py::ssize_t>(n), 4, 4});
        const double* pt = T.data();
        double* po = out.mutable_data();
        {
          py::gil_scoped_release release;
          check_transforms(pt, n, "T");
          invert_batch(pt, n, po);
        }
        return out;
      },
      py::arg("T"), "rigid inverse of (N,4,4)");
  m.def(
      "transform_apply",
      [](const CArray& T, const CArray& p) {
        const std::size_t nt = batch_size(T, {4, 4}, "T");
        const std::size_t n = batch_size(p, {3}, "points");
        if (nt != 1 && nt != n) throw py::value_error("T: must have 1 row or one per point");
        CArray out = empty({static_cast<py::ssize_t>(n), 3});
        const double *pt = T.data(), *pp = p.data();
        double* po = out.mutable_data();
        {
          py::gil_scoped_release release;
          check_transforms(pt, nt, "T");
          check_finite(pp, n, 3, "points");
          apply_batch(pt, nt, pp, n, po);
        }
        return out;
      },
      py::arg("T"), py::arg("points"), "T @ p for (N,3) points, T (1,4,4) or (N,4,4)");
  m.def(
      "check_transforms",
      [](const CArray& T, const std::string& name) {
        const std::size_t n = batch_size(T, {4, 4}, name.c_str());
        const double* p = T.data();
        py::gil_scoped_release release;
        check_transforms(p, n, name.c_str());
      },
      py::arg("T"), py::arg("name") = "T", "raise ValueError at the first non-rigid (N,4,4) entry");

  py::class_<FrameGraph>(m, "FrameGraph", "Named frames joined by rigid transforms; T_a_b maps points in b into a.")
      .def(py::init<>())
      .def(
          "set",
          [](FrameGraph& g, const std::string& a, const std::string& b, const Eigen::Matrix4d& T) {
            g.set(a, b, transform_from_matrix(T));
          },
          py::arg("a"), py::arg("b"), py::arg("T_a_b"))
      .def(
          "get",
          [](const FrameGraph& g, const std::string& a, const std::string& b) -> Eigen::Matrix4d {
            return g.get(a, b).matrix();
          },
          py::arg("a"), py::arg("b"))
      .def("path", &FrameGraph::path, py::arg("a"), py::arg("b"))
      .def("has_frame", &FrameGraph::has_frame, py::arg("name"))
      .def("frames", &FrameGraph::frames)
      .def("remove", &FrameGraph::remove, py::arg("a"), py::arg("b"));
}
