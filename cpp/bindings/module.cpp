// The extension module hp6glue._core: registers every bind_*.cpp and maps C++ exceptions onto the
// Python hierarchy in hp6glue.errors.
#include <pybind11/pybind11.h>

#include "hp6glue/error.hpp"

namespace py = pybind11;

void bind_rotation(py::module_& m);
void bind_transform(py::module_& m);
void bind_kinematics(py::module_& m);
void bind_collision(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "hp6glue C++ core: rotations, transforms, kinematics and collision (use the hp6glue package API).";
  m.attr("__version__") = HP6GLUE_VERSION;

  // hp6glue.errors is pure Python and imports nothing from _core, so this cannot cycle.
  py::module_ errors = py::module_::import("hp6glue.errors");
  // Leaked on purpose: the translator may run until interpreter shutdown.
  static py::handle input_error = py::object(errors.attr("InputError")).release();
  static py::handle unreachable_error = py::object(errors.attr("UnreachableError")).release();
  static py::handle base_error = py::object(errors.attr("Hp6glueError")).release();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const hp6glue::InputError& e) {
      PyErr_SetString(input_error.ptr(), e.what());
    } catch (const hp6glue::UnreachableError& e) {
      PyErr_SetString(unreachable_error.ptr(), e.what());
    } catch (const hp6glue::Error& e) {
      PyErr_SetString(base_error.ptr(), e.what());
    }
  });

  bind_rotation(m);
  bind_transform(m);
  bind_kinematics(m);
  bind_collision(m);
}
