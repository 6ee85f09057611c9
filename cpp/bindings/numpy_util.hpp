// Helpers shared by the bind_*.cpp files: C-contiguous float64 arrays in and out, shape checks that
// raise ValueError naming the argument.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstddef>
#include <initializer_list>
#include <sstream>
#include <string>
#include <vector>

namespace hp6glue::py_util {

namespace py = pybind11;
using CArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

inline std::string shape_str(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  if (a.ndim() == 1) s << ",";
  s << ")";
  return s.str();
}

/// Checks that `a` has shape (N, tail...) and returns N.
inline std::size_t batch_size(const CArray& a, const std::vector<py::ssize_t>& tail, const char* name) {
  bool ok = a.ndim() == static_cast<py::ssize_t>(tail.size() + 1);
  py::ssize_t k = 1;
  for (auto d : tail) {
    if (!ok) break;
    ok = a.shape(k++) == d;
  }
  if (!ok) {
    std::ostringstream s;
    s << name << ": expected shape (N";
    for (auto d : tail) s << ", " << d;
    s << "), got " << shape_str(a);
    throw py::value_error(s.str());
  }
  return static_cast<std::size_t>(a.shape(0));
}

inline CArray empty(std::vector<py::ssize_t> shape) { return CArray(shape); }

/// A dict of named results, e.g. dict_of({{"q", q}, {"status", status}}).
inline py::dict dict_of(std::initializer_list<std::pair<const char*, py::object>> items) {
  py::dict d;
  for (const auto& [key, value] : items) d[key] = value;
  return d;
}

}  // namespace hp6glue::py_util

namespace pybind11::detail {

/// Float64 array arguments refuse complex values: forcecast would drop the imaginary part with only a
/// warning. Everything else converts as before.
template <>
struct type_caster<hp6glue::py_util::CArray> : pyobject_caster<hp6glue::py_util::CArray> {
  bool load(handle src, bool convert) {
    const array a = isinstance<array>(src) ? reinterpret_borrow<array>(src) : array::ensure(src);
    if (a && a.dtype().kind() == 'c') throw value_error("complex values are not accepted");
    return pyobject_caster<hp6glue::py_util::CArray>::load(src, convert);
  }
};

}  // namespace pybind11::detail
