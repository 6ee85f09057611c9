// Bindings of robot_model.hpp and kinematics.hpp: the robot model, batched FK / Jacobian, closed-form
// and numeric IK, configuration flags, path IK and pulses. Heavy loops run with the GIL released.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <sys/mman.h>

#include <cmath>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <new>
#include <optional>
#include <string>
#include <vector>

#include "hp6glue/kinematics.hpp"
#include "hp6glue/robot_model.hpp"
#include "hp6glue/transform.hpp"
#include "numpy_util.hpp"

namespace py = pybind11;
using hp6glue::py_util::batch_size;
using hp6glue::py_util::CArray;
using hp6glue::py_util::dict_of;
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

using U8Array = py::array_t<std::uint8_t>;

// Recycles the large output buffers of the closed-form IK between calls. A fresh array of more than
// 128 kB is a new mmap that page-faults (and is zeroed by the kernel) on first touch: for 2000-pose
// chunks that cost ~0.07 us per pose with K = 8 and ~0.27 us with K = 32, as much as a quarter of the
// solve. A recycled buffer is already mapped. The pool keeps at most kMaxBuffers buffers, kMaxHeld bytes.
class BufferPool {
 public:
  static constexpr std::size_t kMinBytes = 64 * 1024, kMaxHeld = 64u << 20, kMaxBuffers = 32;
  static BufferPool& instance() {
    static BufferPool* pool = new BufferPool;  // never destroyed: arrays may outlive static destruction
    return *pool;
  }
  void* acquire(std::size_t bytes) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (std::size_t i = 0; i < free_.size(); ++i)
        if (free_[i].bytes == bytes) {
          void* p = free_[i].ptr;
          held_ -= bytes;
          free_[i] = free_.back();
          free_.pop_back();
          return p;
        }
    }
    return allocate(bytes);
  }
  void release(void* p, std::size_t bytes) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (held_ + bytes <= kMaxHeld && free_.size() < kMaxBuffers) {
        free_.push_back({p, bytes});
        held_ += bytes;
        return;
      }
    }
    std::free(p);
  }

 private:
  // Arrays of several MB (one call on many poses) on 2 MB pages where the kernel allows it (transparent
  // huge pages in "madvise" mode): a 4 kB page faults once per 4 kB written, a huge page once per 2 MB,
  // which halves the cost per pose of one call on 1M poses against 2000-pose calls.
  static constexpr std::size_t kHuge = std::size_t{2} << 20;
  static void* allocate(std::size_t bytes) {
    void* p = nullptr;
    if (bytes >= 2 * kHuge) {
      p = std::aligned_alloc(kHuge, (bytes + kHuge - 1) / kHuge * kHuge);
#ifdef MADV_HUGEPAGE
      if (p) madvise(p, bytes, MADV_HUGEPAGE);
#endif
    } else {
      p = std::malloc(bytes);
    }
    if (!p) throw std::bad_alloc();
    return p;
  }
  struct Block {
    void* ptr;
    std::size_t bytes;
  };
  std::mutex mutex_;
  std::vector<Block> free_;
  std::size_t held_ = 0;
};

/// An uninitialised C-contiguous array; large ones come from (and return to) the BufferPool.
template <class T>
py::array_t<T> pooled_array(const std::vector<py::ssize_t>& shape) {
  std::size_t count = 1;
  for (auto d : shape) count *= static_cast<std::size_t>(d);
  const std::size_t bytes = count * sizeof(T);
  if (bytes < BufferPool::kMinBytes) return py::array_t<T>(shape);
  struct Owner {
    void* ptr;
    std::size_t bytes;
  };
  auto owner = std::make_unique<Owner>(Owner{nullptr, bytes});
  owner->ptr = BufferPool::instance().acquire(bytes);
  T* data = static_cast<T*>(owner->ptr);
  py::capsule base(owner.get(), [](void* o) {
    std::unique_ptr<Owner> b(static_cast<Owner*>(o));
    BufferPool::instance().release(b->ptr, b->bytes);
  });
  owner.release();  // the capsule owns it now
  return py::array_t<T>(shape, data, base);
}
static_assert(sizeof(bool) == 1, "numpy bool arrays are written as bytes");

const double* pose_or_null(const std::optional<CArray>& tool, Eigen::Matrix<double, 4, 4, Eigen::RowMajor>& buf) {
  if (!tool) return nullptr;
  if (tool->ndim() != 2 || tool->shape(0) != 4 || tool->shape(1) != 4)
    throw py::value_error("tool: expected shape (4, 4), got " + hp6glue::py_util::shape_str(*tool));
  std::copy(tool->data(), tool->data() + 16, buf.data());
  hp6glue::check_transforms(buf.data(), 1, "tool");
  return buf.data();
}

hp6glue::IkSimd simd_by_name(const std::string& name) {
  if (name == "best") return hp6glue::IkSimd::Best;
  for (auto s : {hp6glue::IkSimd::Avx512, hp6glue::IkSimd::Avx2, hp6glue::IkSimd::Scalar})
    if (name == hp6glue::ik_simd_name(s)) return s;
  throw py::value_error("simd: expected 'best', 'AVX-512', 'AVX2' or 'scalar', got '" + name + "'");
}

hp6glue::ArmGeometry geometry_or_throw(const RobotModel& m, bool allow_approximate) {
  std::string why;
  const auto g = hp6glue::detect_arm_geometry(m, 0.05, &why);
  if (!g) throw py::value_error("no closed-form IK for this robot: " + why);
  if (!allow_approximate && !g->exact())
    throw py::value_error("the URDF departs from the closed-form layout by " + std::to_string(g->deviation) +
                          " (m/rad): use the numeric solver seeded from the approximate closed form");
  return *g;
}

hp6glue::RconfConvention convention(const std::string& flip_rule, bool invert_flip, bool invert_elbow,
                                    bool invert_front, double turn_threshold, bool turn_signed) {
  hp6glue::RconfConvention c;
  if (flip_rule == "b_sign")
    c.flip_rule = hp6glue::RconfConvention::FlipRule::BSign;
  else if (flip_rule == "r_range")
    c.flip_rule = hp6glue::RconfConvention::FlipRule::RRange;
  else
    throw py::value_error("flip_rule: expected 'b_sign' or 'r_range', got '" + flip_rule + "'");
  c.invert_flip = invert_flip;
  c.invert_elbow = invert_elbow;
  c.invert_front = invert_front;
  c.turn_threshold = turn_threshold;
  c.turn_signed = turn_signed;
  return c;
}

const char* geometry_type(hp6glue::CollisionGeometry::Type t) {
  switch (t) {
    case hp6glue::CollisionGeometry::Type::Mesh:
      return "mesh";
    case hp6glue::CollisionGeometry::Type::Box:
      return "box";
    case hp6glue::CollisionGeometry::Type::Cylinder:
      return "cylinder";
    case hp6glue::CollisionGeometry::Type::Sphere:
      return "sphere";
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

  m.def(
      "kin_jacobian",
      [](const RobotModel& r, const CArray& q, const std::string& frame) {
        const std::size_t n = check_q(r, q);
        r.frame_anchor(frame);  // unknown frame -> ValueError before the GIL is released
        const auto dof = static_cast<py::ssize_t>(r.dof());
        CArray out = empty({static_cast<py::ssize_t>(n), 6, dof});
        const double* pq = q.data();
        double* po = out.mutable_data();
        py::gil_scoped_release release;
        jacobian_batch(r, pq, n, frame, po);
        return out;
      },
      py::arg("model"), py::arg("q"), py::arg("frame") = "");
  m.def(
      "kin_arm_geometry",
      [](const RobotModel& r, double max_deviation) -> py::object {
        std::string why;
        const auto g = detect_arm_geometry(r, max_deviation, &why);
        if (!g) return py::make_tuple(py::none(), why);
        py::dict d;
        d["shoulder"] = Eigen::Vector2d(g->shoulder);
        d["upper_arm"] = Eigen::Vector2d(g->upper_arm);
        d["forearm"] = Eigen::Vector2d(g->forearm);
        d["sign"] = std::vector<double>(g->sign.begin(), g->sign.end());
        d["deviation"] = g->deviation;
        d["exact"] = g->exact();
        return py::make_tuple(d, std::string());
      },
      py::arg("model"), py::arg("max_deviation") = 0.05);
  m.def("kin_turn_joints", &turn_joints, py::arg("model"));
  m.def(
      "kin_ik_slots",
      [](const RobotModel& r, bool turns) {
        const auto slots = ik_slots(r, turns);
        py::array_t<int> out({static_cast<py::ssize_t>(slots.size()), py::ssize_t{4}});
        auto a = out.mutable_unchecked<2>();
        for (std::size_t k = 0; k < slots.size(); ++k) {
          a(k, 0) = slots[k].shoulder;
          a(k, 1) = slots[k].elbow;
          a(k, 2) = slots[k].wrist;
          a(k, 3) = static_cast<int>(slots[k].turns);
        }
        return out;
      },
      py::arg("model"), py::arg("turns") = true, "(K, 4): shoulder, elbow, wrist, turn mask of each slot");
  m.def(
      "kin_ik_closed_form",
      [](const RobotModel& r, const CArray& T, const std::optional<CArray>& tool, bool turns, bool allow_approximate,
         const std::string& simd) {
        const std::size_t n = batch_size(T, {4, 4}, "T");
        const hp6glue::IkSimd which = simd_by_name(simd);
        const ArmGeometry g = geometry_or_throw(r, allow_approximate);
        Eigen::Matrix<double, 4, 4, Eigen::RowMajor> tbuf;
        const double* pt = pose_or_null(tool, tbuf);
        const auto K = static_cast<py::ssize_t>(ik_slots(r, turns).size());
        const auto N = static_cast<py::ssize_t>(n);
        auto q = pooled_array<double>({N, K, 6}), margin = pooled_array<double>({N, K}),
             ws = pooled_array<double>({N, K}), ss = pooled_array<double>({N, K}), es = pooled_array<double>({N, K});
        auto exists = pooled_array<bool>({N, K}), valid = pooled_array<bool>({N, K});
        auto solver = pooled_array<std::uint8_t>({N, K}), status = pooled_array<std::uint8_t>({N});
        IkOutput out;
        out.q = q.mutable_data();
        // numpy bools are one byte holding 0 or 1: the core writes them directly (no conversion copy).
        out.exists = reinterpret_cast<std::uint8_t*>(exists.mutable_data());
        out.valid = reinterpret_cast<std::uint8_t*>(valid.mutable_data());
        out.limit_margin = margin.mutable_data();
        out.wrist_sing = ws.mutable_data();
        out.shoulder_sing = ss.mutable_data();
        out.elbow_sing = es.mutable_data();
        out.solver = solver.mutable_data();
        out.status = status.mutable_data();
        const double* pT = T.data();
        {
          py::gil_scoped_release release;
          check_transforms(pT, n, "T");
          ik_closed_form(r, g, pT, n, pt, turns, out, which);
        }
        return dict_of({{"q", q},
                        {"exists", exists},
                        {"valid", valid},
                        {"limit_margin", margin},
                        {"wrist_singularity", ws},
                        {"shoulder_singularity", ss},
                        {"elbow_singularity", es},
                        {"solver", solver},
                        {"status", status}});
      },
      py::arg("model"), py::arg("T"), py::arg("tool") = py::none(), py::arg("turns") = true,
      py::arg("allow_approximate") = false, py::arg("simd") = "best",
      "simd: 'best', or one of kin_ik_simd_available() to force it (tests, benchmarks)");
  m.def(
      "kin_ik_simd_available",
      [] {
        std::vector<std::string> out;
        for (auto s : hp6glue::ik_simd_available()) out.emplace_back(hp6glue::ik_simd_name(s));
        return out;
      },
      "The closed-form IK's instruction sets on this build and CPU, widest first (the first is 'best').");
  m.def(
      "kin_ik_numeric",
      [](const RobotModel& r, const CArray& T, const CArray& seeds, const std::optional<CArray>& tool,
         const std::string& solver, double eps, int max_iterations, double tolerance) {
        const std::size_t n = batch_size(T, {4, 4}, "T");
        if (check_q(r, seeds, "seeds") != n) throw py::value_error("seeds: need one row per pose");
        Eigen::Matrix<double, 4, 4, Eigen::RowMajor> tbuf;
        const double* pt = pose_or_null(tool, tbuf);
        NumericIkOptions opt;
        if (solver == "lma")
          opt.solver = IkSolver::KdlLma;
        else if (solver == "nr_jl")
          opt.solver = IkSolver::KdlNrJl;
        else
          throw py::value_error("solver: expected 'lma' or 'nr_jl', got '" + solver + "'");
        opt.eps = eps;
        opt.max_iterations = max_iterations;
        opt.tolerance = tolerance;
        const auto N = static_cast<py::ssize_t>(n);
        CArray q = empty({N, static_cast<py::ssize_t>(r.dof())});
        U8Array conv({N}), inl({N});
        double* pq = q.mutable_data();
        std::uint8_t *pc = conv.mutable_data(), *pi = inl.mutable_data();
        const double *pT = T.data(), *ps = seeds.data();
        {
          py::gil_scoped_release release;
          check_transforms(pT, n, "T");
          ik_numeric(r, pT, n, pt, ps, opt, pq, pc, pi);
        }
        py::dict d;
        d["q"] = q;
        d["converged"] = conv;
        d["in_limits"] = inl;
        return d;
      },
      py::arg("model"), py::arg("T"), py::arg("seeds"), py::arg("tool") = py::none(), py::arg("solver") = "lma",
      py::arg("eps") = 1e-10, py::arg("max_iterations") = 500, py::arg("tolerance") = 1e-9);
  m.def(
      "kin_rconf",
      [](const RobotModel& r, const CArray& q, const std::string& flip_rule, bool invert_flip, bool invert_elbow,
         bool invert_front, double turn_threshold, bool turn_signed) {
        const std::size_t n = batch_size(q, {6}, "q");
        const ArmGeometry g = geometry_or_throw(r, true);
        const RconfConvention c =
            convention(flip_rule, invert_flip, invert_elbow, invert_front, turn_threshold, turn_signed);
        py::array_t<std::int8_t> out({static_cast<py::ssize_t>(n), py::ssize_t{6}});
        const double* pq = q.data();
        std::int8_t* po = out.mutable_data();
        py::gil_scoped_release release;
        rconf_batch(g, c, pq, n, po);
        return out;
      },
      py::arg("model"), py::arg("q"), py::arg("flip_rule") = "b_sign", py::arg("invert_flip") = false,
      py::arg("invert_elbow") = false, py::arg("invert_front") = false, py::arg("turn_threshold") = M_PI,
      py::arg("turn_signed") = false, "(N, 6) RCONF l, m, n, o, p, q of joint solutions (NaN rows give garbage)");
  m.def(
      "kin_singularity_distances",
      [](const RobotModel& r, const CArray& q) {
        const std::size_t n = batch_size(q, {6}, "q");
        const ArmGeometry g = geometry_or_throw(r, true);
        CArray out = empty({static_cast<py::ssize_t>(n), 3});
        const double* pq = q.data();
        double* po = out.mutable_data();
        py::gil_scoped_release release;
        singularity_distances(g, pq, n, po);
        return out;
      },
      py::arg("model"), py::arg("q"), "(N, 3): wrist (rad), shoulder (m), elbow (rad) singularity distances");
  m.def(
      "kin_path_ik",
      [](const RobotModel& r, const CArray& T, const std::optional<CArray>& tool, std::vector<double> max_step,
         double spin_min, double spin_max, double spin_step, double wrist_sing, double shoulder_sing, double elbow_sing,
         std::vector<double> q_start, int start_branch) {
        const std::size_t n = batch_size(T, {4, 4}, "T");
        const ArmGeometry g = geometry_or_throw(r, false);
        Eigen::Matrix<double, 4, 4, Eigen::RowMajor> tbuf;
        const double* pt = pose_or_null(tool, tbuf);
        PathIkOptions opt;
        opt.max_step = std::move(max_step);
        opt.spin_min = spin_min;
        opt.spin_max = spin_max;
        opt.spin_step = spin_step;
        opt.wrist_singularity = wrist_sing;
        opt.shoulder_singularity = shoulder_sing;
        opt.elbow_singularity = elbow_sing;
        opt.q_start = std::move(q_start);
        opt.start_branch = start_branch;
        if (start_branch > 7) throw py::value_error("start_branch: expected -1 or 0..7");
        const double* pT = T.data();
        PathIkResult res;
        {
          py::gil_scoped_release release;
          check_transforms(pT, n, "T");
          res = path_ik(r, g, pT, n, pt, opt);
        }
        const auto N = static_cast<py::ssize_t>(n);
        CArray q = empty({N, 6}), spin = empty({N}), step = empty({N});
        U8Array status({N});
        py::array_t<int> branch({N});
        std::copy(res.q.begin(), res.q.end(), q.mutable_data());
        std::copy(res.spin.begin(), res.spin.end(), spin.mutable_data());
        std::copy(res.step.begin(), res.step.end(), step.mutable_data());
        std::copy(res.status.begin(), res.status.end(), status.mutable_data());
        std::copy(res.branch.begin(), res.branch.end(), branch.mutable_data());
        return dict_of({{"q", q},
                        {"spin", spin},
                        {"step", step},
                        {"status", status},
                        {"branch", branch},
                        {"first_failure", py::int_(res.first_failure)},
                        {"reason", py::int_(static_cast<int>(res.reason))},
                        {"message", py::str(res.message)}});
      },
      py::arg("model"), py::arg("T"), py::arg("tool") = py::none(), py::arg("max_step") = std::vector<double>{},
      py::arg("spin_min") = 0.0, py::arg("spin_max") = 0.0, py::arg("spin_step") = 0.0872664625997165,
      py::arg("wrist_singularity") = 0.0872664625997165, py::arg("shoulder_singularity") = 0.05,
      py::arg("elbow_singularity") = 0.0349065850398866, py::arg("q_start") = std::vector<double>{},
      py::arg("start_branch") = -1);
  m.def(
      "kin_joints_to_pulses",
      [](const CArray& q, std::vector<double> ratios, std::vector<double> zeros) {
        const std::size_t dof = ratios.size();
        const std::size_t n = batch_size(q, {static_cast<py::ssize_t>(dof)}, "q");
        py::array_t<std::int64_t> out({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(dof)});
        joints_to_pulses({ratios, zeros}, q.data(), n, dof, out.mutable_data());
        return out;
      },
      py::arg("q"), py::arg("pulses_per_deg"), py::arg("zero_pulse"));
  m.def(
      "kin_pulses_to_joints",
      [](const py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>& p, std::vector<double> ratios,
         std::vector<double> zeros) {
        const std::size_t dof = ratios.size();
        if (p.ndim() != 2 || static_cast<std::size_t>(p.shape(1)) != dof)
          throw py::value_error("pulses: expected shape (N, " + std::to_string(dof) + ")");
        const auto n = static_cast<std::size_t>(p.shape(0));
        CArray out = empty({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(dof)});
        pulses_to_joints({ratios, zeros}, p.data(), n, dof, out.mutable_data());
        return out;
      },
      py::arg("pulses"), py::arg("pulses_per_deg"), py::arg("zero_pulse"));
  m.def(
      "kin_pulse_config_from_rc1g",
      [](const std::string& text, std::size_t axes, const std::string& source) {
        const PulseConfig c = pulse_config_from_rc1g(text, axes, source);
        return py::make_tuple(c.pulses_per_deg, c.zero_pulse);
      },
      py::arg("text"), py::arg("axes") = 6, py::arg("source") = "RC1G");
}
