// Bindings of robot_model.hpp and kinematics.hpp: the robot model, batched FK / Jacobian, closed-form
// and numeric IK, configuration flags, path IK and pulses. Heavy loops run with the GIL released.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>

#include "hp6glue/robot_model.hpp"
#include "numpy_util.hpp"

namespace py = pybind11;
using hp6glue::py_util::batch_size;
using hp6glue::py_util::CArray;
using hp6glue::py_util::empty;

namespace {

using hp6glue::RobotModel;

std::size_t check_q(const RobotModel& m, const CArray& q, const char* name = "q") {
  const std::size_t n = batch_size(q, {static_cast<py::ssize_t>(m.dof())}, name);
  const double* p = q.data();
  for (std::size_t i = 0; i < n * m.dof(); ++i)
    if (!std::isfinite(p[i]))
      throw py::value_error(std::string(name) + "[" + std::to_string(i / m.dof()) + "]: not finite");
  return n;
}

const char* geometry_type(hp6glue::CollisionGeometry::Type t) {
  switch (t) {
    case hp6glue::CollisionGeometry::Type::Mesh: return "mesh";
    case hp6glue::CollisionGeometry::Type::Box: return "box";
    case hp6glue::CollisionGeometry::Type::Cylinder: return "cylinder";
    case hp6glue::CollisionGeometry::Type::Sphere: return "sphere";
  }
  return "?";
}

}  // namespace

void bind_kinematics(py::module_& m) {
  using namespace hp6glue;
  py::class_<RobotModel>(m, "RobotModel", "Serial chain loaded from URDF (base to tip); SI units, T_base_x poses.")
      .def_static("from_urdf_file", &RobotModel::from_urdf_file, py::arg("path"), py::arg("base"), py::arg("tip"))
      .def_static("from_urdf_string", &RobotModel::from_urdf_string, py::arg("xml"), py::arg("base"), py::arg("tip"),
                  py::arg("base_dir") = "")
      .def_property_readonly("name", &RobotModel::name)
      .def_property_readonly("dof", &RobotModel::dof)
      .def_property_readonly("joint_names", &RobotModel::joint_names)
      .def_property_readonly("link_names", &RobotModel::link_names)
      .def_property_readonly("frame_names", &RobotModel::frame_names)
      .def_property_readonly("base", &RobotModel::base)
      .def_property_readonly("tip", &RobotModel::tip)
      .def("has_frame", &RobotModel::has_frame, py::arg("frame"))
      .def(
          "limits",
          [](const RobotModel& r) {
            CArray out = empty({static_cast<py::ssize_t>(r.dof()), 3});
            double* p = out.mutable_data();
            for (std::size_t i = 0; i < r.dof(); ++i) {
              p[3 * i] = r.limits()[i].lower;
              p[3 * i + 1] = r.limits()[i].upper;
              p[3 * i + 2] = r.limits()[i].velocity;
            }
            return out;
          },
          "(dof, 3): lower, upper (rad or m), velocity (rad/s or m/s)")
      .def(
          "set_limits",
          [](RobotModel& r, const CArray& lim) {
            batch_size(lim, {3}, "limits");
            if (static_cast<std::size_t>(lim.shape(0)) != r.dof())
              throw py::value_error("limits: expected shape (" + std::to_string(r.dof()) + ", 3)");
            std::vector<JointLimits> v(r.dof());
            const double* p = lim.data();
            for (std::size_t i = 0; i < r.dof(); ++i) v[i] = {p[3 * i], p[3 * i + 1], p[3 * i + 2]};
            r.set_limits(v);
          },
          py::arg("limits"))
      .def(
          "collision_geometry",
          [](const RobotModel& r) {
            py::list out;
            for (const auto& g : r.collision_geometry()) {
              py::dict d;
              d["link"] = g.link;
              d["type"] = geometry_type(g.type);
              d["mesh_path"] = g.mesh_path;
              d["scale"] = Eigen::Vector3d(g.scale);
              d["size"] = Eigen::Vector3d(g.size);
              d["origin"] = Eigen::Matrix4d(g.origin.matrix());
              out.append(d);
            }
            return out;
          },
          "list of dicts: link, type, mesh_path, scale (3,), size (3,), origin (4,4) in the link frame")
      .def(
          "fk",
          [](const RobotModel& r, const CArray& q, const std::string& frame) {
            const std::size_t n = check_q(r, q);
            if (!frame.empty() && !r.has_frame(frame)) r.fk(q.data(), frame);  // throws with the known frames
            CArray out = empty({static_cast<py::ssize_t>(n), 4, 4});
            const double* pq = q.data();
            double* po = out.mutable_data();
            py::gil_scoped_release release;
            r.fk_batch(pq, n, frame, po);
            return out;
          },
          py::arg("q"), py::arg("frame") = "", "q (N, dof) -> (N, 4, 4) pose of frame (default tip) in the base")
      .def(
          "link_poses",
          [](const RobotModel& r, const CArray& q) {
            const std::size_t n = check_q(r, q);
            const auto L = static_cast<py::ssize_t>(r.link_names().size());
            CArray out = empty({static_cast<py::ssize_t>(n), L, 4, 4});
            const double* pq = q.data();
            double* po = out.mutable_data();
            py::gil_scoped_release release;
            r.link_poses_batch(pq, n, po);
            return out;
          },
          py::arg("q"), "q (N, dof) -> (N, L, 4, 4) pose in the base of every link_names entry");
}
