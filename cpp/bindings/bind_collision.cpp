// Bindings of mesh.hpp, collision.hpp and robot_scene.hpp: mesh loading, shapes, the collision scene and the robot
// scene with batched checks, distances and motion checks. Every query runs with the GIL released.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>

#include "hp6glue/collision.hpp"
#include "hp6glue/mesh.hpp"
#include "hp6glue/robot_scene.hpp"
#include "numpy_util.hpp"

namespace py = pybind11;
using hp6glue::py_util::batch_size;
using hp6glue::py_util::CArray;
using hp6glue::py_util::dict_of;
using hp6glue::py_util::empty;

namespace {

using namespace hp6glue;
using IArray = py::array_t<int, py::array::c_style | py::array::forcecast>;

Eigen::Isometry3d pose_from(const CArray& T, const char* name) {
  if (T.ndim() != 2 || T.shape(0) != 4 || T.shape(1) != 4)
    throw py::value_error(std::string(name) + ": expected shape (4, 4), got " + py_util::shape_str(T));
  Eigen::Matrix4d M = Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(T.data());
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if (!M.allFinite() || (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      R.determinant() < 0 || (M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-12)
    throw py::value_error(std::string(name) + ": not a rigid transform");
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = R;
  out.translation() = M.topRightCorner<3, 1>();
  return out;
}

CArray to_array(const Eigen::Isometry3d& T) {
  CArray out = empty({4, 4});
  Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(out.mutable_data()) = T.matrix();
  return out;
}

TriangleMesh mesh_from_arrays(const CArray& vertices, const IArray& triangles, const std::string& name) {
  const std::size_t nv = batch_size(vertices, {3}, "vertices");
  if (triangles.ndim() != 2 || triangles.shape(1) != 3)
    throw py::value_error("triangles: expected shape (N, 3), got " + py_util::shape_str(triangles));
  std::vector<Eigen::Vector3d> v(nv);
  for (std::size_t i = 0; i < nv; ++i) v[i] = Eigen::Map<const Eigen::Vector3d>(vertices.data() + 3 * i);
  std::vector<Eigen::Vector3i> t(static_cast<std::size_t>(triangles.shape(0)));
  for (std::size_t i = 0; i < t.size(); ++i) t[i] = Eigen::Map<const Eigen::Vector3i>(triangles.data() + 3 * i);
  return make_mesh(std::move(v), std::move(t), name);
}

py::tuple mesh_to_arrays(const TriangleMesh& m) {
  CArray v = empty({static_cast<py::ssize_t>(m.vertices.size()), 3});
  IArray t({static_cast<py::ssize_t>(m.triangles.size()), py::ssize_t{3}});
  for (std::size_t i = 0; i < m.vertices.size(); ++i)
    Eigen::Map<Eigen::Vector3d>(v.mutable_data() + 3 * i) = m.vertices[i];
  for (std::size_t i = 0; i < m.triangles.size(); ++i)
    Eigen::Map<Eigen::Vector3i>(t.mutable_data() + 3 * i) = m.triangles[i];
  return py::make_tuple(v, t);
}

const char* shape_type(Shape::Type t) {
  switch (t) {
    case Shape::Type::Mesh:
      return "mesh";
    case Shape::Type::Box:
      return "box";
    case Shape::Type::Cylinder:
      return "cylinder";
    case Shape::Type::Sphere:
      return "sphere";
  }
  return "?";
}

py::dict check_dict(const std::vector<CheckResult>& r) {
  const auto n = static_cast<py::ssize_t>(r.size());
  py::array_t<bool> collision(n), clearance(n);
  IArray pair({n, py::ssize_t{2}});
  CArray distance = empty({n});
  for (py::ssize_t i = 0; i < n; ++i) {
    collision.mutable_data()[i] = r[i].collision;
    clearance.mutable_data()[i] = r[i].clearance_violation;
    pair.mutable_data()[2 * i] = r[i].body_a;
    pair.mutable_data()[2 * i + 1] = r[i].body_b;
    distance.mutable_data()[i] = r[i].distance;
  }
  return dict_of(
      {{"collision", collision}, {"clearance_violation", clearance}, {"pair", pair}, {"distance", distance}});
}

py::dict distance_dict(const std::vector<DistanceResult>& r) {
  const auto n = static_cast<py::ssize_t>(r.size());
  CArray distance = empty({n}), pa = empty({n, 3}), pb = empty({n, 3});
  IArray pair({n, py::ssize_t{2}});
  for (py::ssize_t i = 0; i < n; ++i) {
    distance.mutable_data()[i] = r[i].distance;
    pair.mutable_data()[2 * i] = r[i].body_a;
    pair.mutable_data()[2 * i + 1] = r[i].body_b;
    Eigen::Map<Eigen::Vector3d>(pa.mutable_data() + 3 * i) = r[i].point_a;
    Eigen::Map<Eigen::Vector3d>(pb.mutable_data() + 3 * i) = r[i].point_b;
  }
  return dict_of({{"distance", distance}, {"pair", pair}, {"point_a", pa}, {"point_b", pb}});
}

py::dict motion_dict(const MotionResult& m, const std::vector<MotionResult>& per) {
  py::dict d;
  d["collision"] = m.collision;
  d["segment"] = m.collision ? static_cast<py::ssize_t>(m.segment) : py::ssize_t{-1};
  d["fraction"] = m.fraction;
  d["pair"] = py::make_tuple(m.contact.body_a, m.contact.body_b);
  d["clearance_violation"] = m.contact.clearance_violation;
  d["distance"] = m.contact.distance;
  d["states_checked"] = m.states_checked;
  const auto n = static_cast<py::ssize_t>(per.size());
  py::array_t<bool> col(n);
  CArray frac = empty({n});
  IArray pair({n, py::ssize_t{2}});
  for (py::ssize_t i = 0; i < n; ++i) {
    col.mutable_data()[i] = per[i].collision;
    frac.mutable_data()[i] = per[i].fraction;
    pair.mutable_data()[2 * i] = per[i].contact.body_a;
    pair.mutable_data()[2 * i + 1] = per[i].contact.body_b;
  }
  d["segment_collision"] = col;
  d["segment_fraction"] = frac;
  d["segment_pair"] = pair;
  return d;
}

// Frame poses (N, F, 4, 4) -> per configuration vectors of isometries.
std::vector<std::vector<Eigen::Isometry3d>> frame_batches(const CollisionScene& s, const CArray& poses) {
  const auto F = static_cast<py::ssize_t>(s.num_frames() - 1);
  const CArray& p = poses;
  const std::size_t n = batch_size(p, {F, 4, 4}, "frame_poses");
  std::vector<std::vector<Eigen::Isometry3d>> out(n, std::vector<Eigen::Isometry3d>(static_cast<std::size_t>(F)));
  for (std::size_t i = 0; i < n; ++i)
    for (py::ssize_t f = 0; f < F; ++f) {
      const Eigen::Matrix4d M =
          Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(p.data() + (i * F + f) * 16);
      if (!M.allFinite()) throw py::value_error("frame_poses: not finite");
      out[i][static_cast<std::size_t>(f)].matrix() = M;
    }
  return out;
}

std::size_t check_q(const RobotScene& r, const CArray& q, const char* name) {
  const std::size_t n = batch_size(q, {static_cast<py::ssize_t>(r.dof())}, name);
  for (std::size_t i = 0; i < n * r.dof(); ++i)
    if (!std::isfinite(q.data()[i]))
      throw py::value_error(std::string(name) + "[" + std::to_string(i / r.dof()) + "]: not finite");
  return n;
}

}  // namespace

void bind_collision(py::module_& m) {
  m.def(
      "load_mesh",
      [](const std::string& path, const Eigen::Vector3d& scale) {
        TriangleMesh mesh;
        {
          py::gil_scoped_release release;
          mesh = load_mesh(path, scale);
        }
        return mesh_to_arrays(mesh);
      },
      py::arg("path"), py::arg("scale") = Eigen::Vector3d::Ones(),
      "Loads a mesh file with assimp -> (vertices (V, 3) float64 in m after scale, triangles (T, 3) int32).");

  py::class_<Shape>(m, "Shape", "Collision shape in its own frame: box, cylinder (axis z), sphere or mesh.")
      .def_static("box", &Shape::box, py::arg("size"))
      .def_static("cylinder", &Shape::cylinder, py::arg("radius"), py::arg("length"))
      .def_static("sphere", &Shape::sphere, py::arg("radius"))
      .def_static(
          "mesh",
          [](const CArray& v, const IArray& t, const std::string& name) {
            return Shape::from_mesh(mesh_from_arrays(v, t, name));
          },
          py::arg("vertices"), py::arg("triangles"), py::arg("name") = "mesh")
      .def_static(
          "mesh_file",
          [](const std::string& path, const Eigen::Vector3d& scale) {
            py::gil_scoped_release release;
            return Shape::from_mesh(load_mesh(path, scale));
          },
          py::arg("path"), py::arg("scale") = Eigen::Vector3d::Ones())
      .def_property_readonly("type", [](const Shape& s) { return shape_type(s.type); })
      .def_readonly("size", &Shape::size)
      .def_readonly("radius", &Shape::radius)
      .def_readonly("length", &Shape::length)
      .def_property_readonly("triangles", [](const Shape& s) { return s.mesh ? s.mesh->triangles.size() : 0; })
      .def("mesh_arrays", [](const Shape& s) {
        if (!s.mesh) throw py::value_error("not a mesh shape");
        return mesh_to_arrays(*s.mesh);
      });

  py::class_<CollisionScene>(m, "CollisionScene",
                             "Bodies on frames (frame 0 fixed); allowed and clearance pairs; batched queries.")
      .def(py::init<>())
      .def("add_frame", &CollisionScene::add_frame, py::arg("name"))
      .def("frame_index", &CollisionScene::frame_index, py::arg("name"))
      .def_property_readonly("num_frames", &CollisionScene::num_frames)
      .def(
          "add_body",
          [](CollisionScene& s, const std::string& name, int frame, const Shape& shape, const CArray& T) {
            return s.add_body(name, frame, shape, pose_from(T, "T_frame_body"));
          },
          py::arg("name"), py::arg("frame"), py::arg("shape"), py::arg("T_frame_body"))
      .def(
          "set_body_pose",
          [](CollisionScene& s, int body, const CArray& T) { s.set_body_pose(body, pose_from(T, "T_frame_body")); },
          py::arg("body"), py::arg("T_frame_body"))
      .def("set_body_enabled", &CollisionScene::set_body_enabled, py::arg("body"), py::arg("enabled"))
      .def("body_index", &CollisionScene::body_index, py::arg("name"))
      .def_property_readonly("body_names",
                             [](const CollisionScene& s) {
                               std::vector<std::string> out;
                               for (std::size_t i = 0; i < s.num_bodies(); ++i)
                                 out.push_back(s.body_name(static_cast<int>(i)));
                               return out;
                             })
      .def("body_frame", &CollisionScene::body_frame, py::arg("body"))
      .def("body_shape", &CollisionScene::body_shape, py::arg("body"))
      .def(
          "body_pose", [](const CollisionScene& s, int body) { return to_array(s.body_pose(body)); }, py::arg("body"))
      .def("body_triangles", &CollisionScene::body_triangles, py::arg("body"))
      .def("allow", &CollisionScene::allow, py::arg("a"), py::arg("b"), py::arg("allowed") = true)
      .def("allowed", &CollisionScene::allowed, py::arg("a"), py::arg("b"))
      .def("set_clearance", &CollisionScene::set_clearance, py::arg("a"), py::arg("b"), py::arg("margin"))
      .def("clearance", &CollisionScene::clearance, py::arg("a"), py::arg("b"))
      .def("active_pairs", &CollisionScene::active_pairs)
      .def(
          "check",
          [](const CollisionScene& s, const CArray& frame_poses) {
            auto batches = frame_batches(s, frame_poses);
            std::vector<CheckResult> out(batches.size());
            {
              py::gil_scoped_release release;
              for (std::size_t i = 0; i < batches.size(); ++i) out[i] = s.check(batches[i].data());
            }
            return check_dict(out);
          },
          py::arg("frame_poses"), "frame_poses (N, F, 4, 4) for frames 1..F -> dict of (N,) arrays")
      .def(
          "distance",
          [](const CollisionScene& s, const CArray& frame_poses, int a, int b) {
            auto batches = frame_batches(s, frame_poses);
            std::vector<DistanceResult> out(batches.size());
            {
              py::gil_scoped_release release;
              for (std::size_t i = 0; i < batches.size(); ++i) out[i] = s.distance(batches[i].data(), a, b);
            }
            return distance_dict(out);
          },
          py::arg("frame_poses"), py::arg("a") = -1, py::arg("b") = -1);

  py::class_<RobotScene>(m, "RobotScene", "A robot's links on FK frames inside a collision scene.")
      .def(py::init([](const RobotModel& model, std::vector<double> q_ref, const py::object& mesh_loader) {
             RobotScene::MeshLoader load;
             if (!mesh_loader.is_none())
               load = [&mesh_loader](const std::string& path, const Eigen::Vector3d& scale) {
                 // mesh_loader(path, scale) -> (vertices (V, 3), triangles (T, 3)); checked again here
                 const py::tuple vt = mesh_loader(path, scale);
                 if (vt.size() != 2) throw py::value_error("mesh_loader must return (vertices, triangles)");
                 return mesh_from_arrays(vt[0].cast<CArray>(), vt[1].cast<IArray>(), path);
               };
             return RobotScene::from_model(model, std::move(q_ref), load);
           }),
           py::arg("model"), py::arg("q_ref") = std::vector<double>{}, py::arg("mesh_loader") = py::none())
      .def_property_readonly("scene", py::overload_cast<>(&RobotScene::scene),
                             py::return_value_policy::reference_internal)
      .def_property_readonly("dof", &RobotScene::dof)
      .def_property_readonly("link_names", &RobotScene::link_names)
      .def("link_frame", &RobotScene::link_frame, py::arg("link"))
      .def(
          "add_link_body",
          [](RobotScene& r, const std::string& link, const std::string& name, const Shape& shape, const CArray& T) {
            return r.add_link_body(link, name, shape, pose_from(T, "T_link_body"));
          },
          py::arg("link"), py::arg("name"), py::arg("shape"), py::arg("T_link_body"))
      .def("allow_adjacent", &RobotScene::allow_adjacent)
      .def(
          "check",
          [](const RobotScene& r, const CArray& q) {
            const std::size_t n = check_q(r, q, "q");
            std::vector<CheckResult> out(n);
            {
              py::gil_scoped_release release;
              r.check(q.data(), n, out.data());
            }
            return check_dict(out);
          },
          py::arg("q"), "q (N, dof) -> dict: collision, clearance_violation (N,) bool, pair (N, 2), distance (N,)")
      .def(
          "distance",
          [](const RobotScene& r, const CArray& q, int a, int b) {
            const std::size_t n = check_q(r, q, "q");
            std::vector<DistanceResult> out(n);
            {
              py::gil_scoped_release release;
              r.distance(q.data(), n, out.data(), a, b);
            }
            return distance_dict(out);
          },
          py::arg("q"), py::arg("a") = -1, py::arg("b") = -1,
          "q (N, dof) -> dict: distance (N,), pair (N, 2), point_a, point_b (N, 3) in the base frame")
      .def(
          "swept_bound",
          [](const RobotScene& r, int body, const std::vector<double>& dq) {
            if (dq.size() != r.dof()) throw py::value_error("dq: expected one value per joint");
            return r.swept_bound(body, dq.data());
          },
          py::arg("body"), py::arg("dq"), "bound (m) on any point's path for joint moves dq, any configuration")
      .def(
          "segment_swept_bound",
          [](const RobotScene& r, int body, const std::vector<double>& q_a, const std::vector<double>& q_b) {
            if (q_a.size() != r.dof() || q_b.size() != r.dof())
              throw py::value_error("q_a, q_b: expected one value per joint");
            return r.swept_bound(body, q_a.data(), q_b.data());
          },
          py::arg("body"), py::arg("q_a"), py::arg("q_b"), "bound (m) on any point's path along q_a -> q_b")
      .def(
          "check_motion",
          [](const RobotScene& r, const CArray& q, double max_step, bool first_only) {
            const std::size_t n = check_q(r, q, "q");
            std::vector<MotionResult> per;
            MotionResult first;
            {
              py::gil_scoped_release release;
              first = r.check_motion(q.data(), n, max_step, first_only, &per);
            }
            return motion_dict(first, per);
          },
          py::arg("q"), py::arg("max_step"), py::arg("first_only") = true,
          "q (N, dof) waypoints; joint-linear segments checked so no body point moves more than max_step (m) "
          "between checked states -> dict with the first contact and per-segment results");
}
