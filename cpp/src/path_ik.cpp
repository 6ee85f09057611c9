// Path IK: one joint solution per pose that follows one closed-form branch, moves the joints as little
// as possible (each joint unwrapped to the turn nearest the previous point), never steps more than the
// configured limit, and optionally spins the tool about its z axis (a round nozzle) to stay feasible.
// Every start branch (and turn) is tried; the run with the fewest failed poses, then the latest first
// failure, then the least joint motion wins.
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

#include "hp6glue/error.hpp"
#include "hp6glue/kinematics.hpp"
#include "kinematics_detail.hpp"

namespace hp6glue {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Entry : detail::IkBranchSet {
  bool computed = false;
};

/// Poses solved together when one is first needed (neighbours at the same spin are usually needed next):
/// SIMD lanes solve them for about the cost of one or two alone.
constexpr std::size_t kPoseBlock = 8;

const char* branch_name(int b) {
  static const char* names[8] = {"front/upper/wrist+", "front/upper/wrist-", "front/lower/wrist+", "front/lower/wrist-",
                                 "rear/upper/wrist+",  "rear/upper/wrist-",  "rear/lower/wrist+",  "rear/lower/wrist-"};
  return b >= 0 && b < 8 ? names[b] : "none";
}

const char* reason_text(PathStatus s) {
  switch (s) {
    case PathStatus::Ok:
      return "ok";
    case PathStatus::Unreachable:
      return "unreachable (no branch reaches the pose at any allowed spin)";
    case PathStatus::JointLimit:
      return "outside the joint limits (no branch inside them)";
    case PathStatus::Singularity:
      return "singularity";
    case PathStatus::ConfigurationChange:
      return "forced configuration change";
    case PathStatus::JointStep:
      return "joint step above the limit";
  }
  return "?";
}

class PathSolver {
 public:
  PathSolver(const RobotModel& model, const ArmGeometry& g, const double* T, std::size_t n, const double* T_tip_tool,
             const PathIkOptions& opt)
      : g_(g), T_(T), n_(n), opt_(opt), lim_(model.limits()), cache_(n) {
    has_tool_ = T_tip_tool != nullptr;
    if (has_tool_) Ti_ = detail::load_pose(T_tip_tool).inverse();
    step_ = opt.max_step.empty() ? std::vector<double>(6, 0.5) : opt.max_step;
    if (step_.size() != 6) throw InvalidArgument("path_ik: max_step needs 6 values");
    for (double s : step_)
      if (!(s > 0)) throw InvalidArgument("path_ik: max_step must be > 0");
    if (!(opt.spin_min <= opt.spin_max)) throw InvalidArgument("path_ik: spin_min > spin_max");
    if (!(opt.spin_step > 0)) throw InvalidArgument("path_ik: spin_step must be > 0");
    if (!(std::abs(opt.spin_min) <= 2 * M_PI && std::abs(opt.spin_max) <= 2 * M_PI))
      throw InvalidArgument("path_ik: the spin range must lie within [-2 pi, 2 pi]");
    check_budget(opt, n);
    // Spin samples, nominal (closest to 0) first.
    const double lo = opt.spin_min, hi = opt.spin_max;
    const double centre = std::clamp(0.0, lo, hi);
    spins_.push_back(centre);
    for (int k = 1;; ++k) {
      bool added = false;
      for (double s : {centre + k * opt.spin_step, centre - k * opt.spin_step})
        if (s >= lo - 1e-12 && s <= hi + 1e-12) spins_.push_back(std::clamp(s, lo, hi)), added = true;
      if (!added) break;
    }
    for (double s : {lo, hi})
      if (std::none_of(spins_.begin(), spins_.end(), [&](double x) { return std::abs(x - s) < 1e-12; }))
        spins_.push_back(s);
    // For each spin sample, all samples nearest first (the search order when continuing from it).
    order_.resize(spins_.size());
    for (std::size_t j = 0; j < spins_.size(); ++j) {
      order_[j].resize(spins_.size());
      for (std::size_t k = 0; k < spins_.size(); ++k) order_[j][k] = k;
      std::stable_sort(order_[j].begin(), order_[j].end(), [&](std::size_t a, std::size_t b) {
        return std::abs(spins_[a] - spins_[j]) < std::abs(spins_[b] - spins_[j]);
      });
    }
  }

  PathIkResult solve() {
    PathIkResult best;
    bool have = false;
    long best_fail = 0;
    double best_motion = 0;
    for (const auto& st : starts()) {
      // Runs that already failed more poses than the best one are abandoned.
      bool pruned = false;
      PathIkResult r = follow(st.index, st.spin, st.q, st.branch, have ? best_fail : -1, &pruned);
      if (pruned) continue;
      long fails = std::count_if(r.status.begin(), r.status.end(), [](std::uint8_t s) { return s != 0; });
      double motion = 0;
      for (double s : r.step) motion += std::isfinite(s) ? s : 0;
      const bool better = !have || fails < best_fail ||
                          (fails == best_fail && (r.first_failure == -1 ? n_ : r.first_failure) >
                                                     (best.first_failure == -1 ? n_ : best.first_failure)) ||
                          (fails == best_fail && r.first_failure == best.first_failure && motion < best_motion);
      if (better) {
        best = std::move(r);
        best_fail = fails;
        best_motion = motion;
        have = true;
      }
    }
    if (!have) {  // nothing valid anywhere: report each pose's reason
      best = empty_result();
      for (std::size_t i = 0; i < n_; ++i) best.status[i] = static_cast<std::uint8_t>(classify_isolated(i));
      finish(best);
    }
    return best;
  }

 private:
  struct Start {
    std::size_t index;
    std::size_t spin;
    int branch;
    std::array<double, 6> q;
  };
  struct Cand {
    bool ok = false, exists = false, in_limits = false, alt_in_limits = false, singular = false, near_singular = false,
         step_ok = false, alt_step_ok = false;
    double step = std::numeric_limits<double>::infinity(), alt_step = std::numeric_limits<double>::infinity();
    std::array<double, 6> q{}, alt{};
  };

  // Refuses spin tables (samples x samples search orders, poses x samples cache pointers) over the budget.
  static void check_budget(const PathIkOptions& opt, std::size_t n) {
    // +2e-12: the sampling loop accepts samples 1e-12 outside the range
    const double samples = std::floor((opt.spin_max - opt.spin_min + 2e-12) / opt.spin_step) + 3;
    const double bytes = samples * samples * sizeof(std::size_t) + double(n) * samples * sizeof(void*);
    if (bytes > double(kPathIkMemoryBudget)) {
      std::ostringstream s;
      s << "path_ik: spin_step " << opt.spin_step << " rad over a spin range of " << opt.spin_max - opt.spin_min
        << " rad and " << n << " poses needs " << bytes / (1 << 20) << " MB of tables, over the budget of "
        << (kPathIkMemoryBudget >> 20) << " MB; use a coarser spin_step";
      throw InvalidArgument(s.str());
    }
  }

  Entry& slot(std::size_t i, std::size_t j) {
    auto& v = cache_[i];
    if (v.empty()) v.resize(spins_.size());  // pointers only: entries are made on first use
    if (!v[j]) {
      used_ += sizeof(Entry);
      if (used_ + spins_.size() * (spins_.size() + n_) * sizeof(void*) > kPathIkMemoryBudget)
        throw InvalidArgument("path_ik: the spin search needs more than the memory budget of " +
                              std::to_string(kPathIkMemoryBudget >> 20) + " MB; use a coarser spin_step");
      v[j] = std::make_unique<Entry>();
    }
    return *v[j];
  }

  // The solutions of pose i at spin j, solved with the other poses of its block at that spin.
  const Entry& entry(std::size_t i, std::size_t j) {
    Entry& e = slot(i, j);
    if (e.computed) return e;
    const std::size_t i0 = i / kPoseBlock * kPoseBlock, i1 = std::min(n_, i0 + kPoseBlock);
    Eigen::Isometry3d T[kPoseBlock];
    Entry* todo[kPoseBlock];
    std::size_t m = 0;
    for (std::size_t k = i0; k < i1; ++k) {
      Entry& ek = slot(k, j);
      if (ek.computed) continue;
      T[m] = detail::load_pose(T_ + 16 * k);
      if (spins_[j] != 0) T[m] = T[m] * Eigen::Isometry3d(Eigen::AngleAxisd(spins_[j], Eigen::Vector3d::UnitZ()));
      if (has_tool_) T[m] = T[m] * Ti_;
      todo[m++] = &ek;
    }
    detail::IkBranchSet solved[kPoseBlock];
    detail::ik_branches_many(g_, T, m, solved);
    for (std::size_t k = 0; k < m; ++k) {
      static_cast<detail::IkBranchSet&>(*todo[k]) = solved[k];
      todo[k]->computed = true;
    }
    return e;
  }

  bool in_limits(const std::array<double, 6>& q) const {
    for (int i = 0; i < 6; ++i)
      if (q[i] < lim_[i].lower - kLimitTolerance || q[i] > lim_[i].upper + kLimitTolerance) return false;
    return true;
  }
  bool singular(const double* s, double factor) const {
    return s[0] < factor * opt_.wrist_singularity || s[1] < factor * opt_.shoulder_singularity ||
           s[2] < factor * opt_.elbow_singularity;
  }

  // The branch's solution at (i, spin j). q: each joint on the turn nearest prev (continuity, limits
  // not considered); alt: each joint on the turn nearest prev among those inside the limits (a jump).
  Cand candidate(std::size_t i, std::size_t j, int b, const std::array<double, 6>* prev) {
    const Entry& e = entry(i, j);
    Cand c;
    if (!e.exists[b]) return c;
    c.exists = true;
    bool alt_ok = true;
    for (int k = 0; k < 6; ++k) {
      const double v = e.q[b][k];
      const double ref = prev ? (*prev)[k] : v;
      c.q[k] = prev ? ref + detail::wrap_pi(v - ref) : v;
      double best = std::numeric_limits<double>::infinity();
      for (double d : {0.0, -2 * M_PI, 2 * M_PI, -4 * M_PI, 4 * M_PI}) {
        const double x = v + d;
        if (x < lim_[k].lower - kLimitTolerance || x > lim_[k].upper + kLimitTolerance) continue;
        if (std::abs(x - ref) < best) best = std::abs(x - ref), c.alt[k] = x;
      }
      alt_ok = alt_ok && std::isfinite(best);
    }
    c.in_limits = in_limits(c.q);
    c.alt_in_limits = alt_ok;
    c.singular = singular(e.sing[b], 1.0);
    c.near_singular = singular(e.sing[b], 3.0);
    auto step_of = [&](const std::array<double, 6>& q, bool* ok) {
      double s = 0, worst = 0;
      if (prev)
        for (int k = 0; k < 6; ++k) {
          const double d = std::abs(q[k] - (*prev)[k]);
          s = std::max(s, d);
          worst = std::max(worst, d / step_[k]);
        }
      *ok = worst <= 1.0;
      return s;
    };
    c.step = step_of(c.q, &c.step_ok);
    c.alt_step = alt_ok ? step_of(c.alt, &c.alt_step_ok) : std::numeric_limits<double>::infinity();
    c.ok = c.in_limits && !c.singular && c.step_ok;
    return c;
  }

  std::vector<Start> starts() {
    std::vector<Start> out;
    const std::vector<int> branches =
        opt_.start_branch >= 0 ? std::vector<int>{opt_.start_branch} : std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7};
    for (std::size_t i = 0; i < n_ && out.empty(); ++i) {
      for (int b : branches) {
        for (std::size_t j = 0; j < spins_.size(); ++j) {
          const Cand c = candidate(i, j, b, nullptr);
          if (!c.exists || c.singular) continue;
          // Every turn of every joint that stays inside the limits is a separate start.
          std::vector<std::array<double, 6>> variants{c.q};
          for (int k = 0; k < 6; ++k) {
            const std::size_t m = variants.size();
            for (std::size_t v = 0; v < m; ++v)
              for (double d : {-2 * M_PI, 2 * M_PI}) {
                auto q = variants[v];
                q[k] += d;
                if (q[k] >= lim_[k].lower - kLimitTolerance && q[k] <= lim_[k].upper + kLimitTolerance)
                  variants.push_back(q);
              }
          }
          bool found = false;
          for (const auto& q : variants)
            if (in_limits(q)) out.push_back({i, j, b, q}), found = true;
          if (found) break;  // the smallest spin that works for this branch
        }
      }
      if (!opt_.q_start.empty() && !out.empty()) {
        if (opt_.q_start.size() != 6) throw InvalidArgument("path_ik: q_start needs 6 values");
        auto dist = [&](const Start& s) {
          double d = 0;
          for (int k = 0; k < 6; ++k) d = std::max(d, std::abs(s.q[k] - opt_.q_start[k]));
          return d;
        };
        const Start nearest = *std::min_element(out.begin(), out.end(),
                                                [&](const Start& a, const Start& b) { return dist(a) < dist(b); });
        out = {nearest};
      }
    }
    return out;
  }

  PathIkResult empty_result() const {
    PathIkResult r;
    r.q.assign(6 * n_, kNaN);
    r.spin.assign(n_, kNaN);
    r.status.assign(n_, 0);
    r.branch.assign(n_, -1);
    r.step.assign(n_, 0);
    return r;
  }

  // A pose no run could start from: why.
  PathStatus classify_isolated(std::size_t i) {
    bool exists = false, inl = false, regular = false;
    for (std::size_t j = 0; j < spins_.size(); ++j)
      for (int b = 0; b < 8; ++b) {
        const Cand c = candidate(i, j, b, nullptr);
        exists = exists || c.exists;
        inl = inl || (c.exists && c.alt_in_limits);
        regular = regular || (c.exists && c.alt_in_limits && !c.singular);
      }
    return !exists   ? PathStatus::Unreachable
           : !inl    ? PathStatus::JointLimit
           : regular ? PathStatus::ConfigurationChange  // only branches other than the requested start
                     : PathStatus::Singularity;
  }

  // size: follow() is one greedy walk whose state (pose, spin, branch, failures) lives in its loop; split, it
  // would pass nine locals between pieces (issue 16 allows a one-line reason).
  PathIkResult follow(std::size_t i0, std::size_t j0, const std::array<double, 6>& q0, int b0, long max_fail,
                      bool* pruned) {
    PathIkResult r = empty_result();
    long fails = static_cast<long>(i0);  // poses before the start cannot be solved
    for (std::size_t i = 0; i < i0; ++i) r.status[i] = static_cast<std::uint8_t>(classify_isolated(i));
    std::array<double, 6> prev = q0;
    std::size_t prev_spin = j0;
    int branch = b0;
    auto store = [&](std::size_t i, const std::array<double, 6>& q, std::size_t j, int b, double step) {
      for (int k = 0; k < 6; ++k) r.q[6 * i + k] = q[k];
      r.spin[i] = spins_[j];
      r.branch[i] = b;
      r.step[i] = step;
    };
    store(i0, q0, j0, b0, 0);
    for (std::size_t i = i0 + 1; i < n_; ++i) {
      const std::vector<std::size_t>& order = order_[prev_spin];
      const double s0 = spins_[prev_spin];
      // 1. Same branch, smallest spin change, then the smaller step.
      Cand best;
      std::size_t best_j = 0;
      double best_ds = std::numeric_limits<double>::infinity();
      for (std::size_t j : order) {
        const double ds = std::abs(spins_[j] - s0);
        if (best.ok && ds > best_ds + 1e-12) break;
        const Cand c = candidate(i, j, branch, &prev);
        if (c.ok && (!best.ok || c.step < best.step)) best = c, best_j = j, best_ds = ds;
      }
      if (best.ok) {
        store(i, best.q, best_j, branch, best.step);
        prev = best.q;
        prev_spin = best_j;
        continue;
      }
      // 2. The branch cannot go on: why, and the nearest way to continue.
      bool same_exists = false, same_inl = false, same_sing_inl = false, same_step_only = false, same_near = false;
      bool other_ok = false, any_exists = false, any_inl = false;
      Cand rec;
      std::size_t rec_j = 0;
      int rec_b = -1;
      for (std::size_t j : order) {
        for (int b = 0; b < 8; ++b) {
          const Cand c = candidate(i, j, b, &prev);
          if (!c.exists) continue;
          any_exists = true;
          any_inl = any_inl || c.alt_in_limits;
          if (b == branch) {
            same_exists = true;
            same_inl = same_inl || c.in_limits;
            same_sing_inl = same_sing_inl || (c.in_limits && c.singular);
            if (c.in_limits && !c.singular && !c.step_ok) {
              same_step_only = true;
              same_near = same_near || c.near_singular;
            }
          } else if (c.alt_in_limits && !c.singular) {
            other_ok = true;
          }
          // Recovery: the nearest solution inside the limits (within the step limit first, singular or
          // not, so that the path continues through a singular stretch on its own branch).
          Cand x = c;
          if (c.alt_in_limits && !(c.in_limits && c.step <= c.alt_step))
            x.q = c.alt, x.step = c.alt_step, x.step_ok = c.alt_step_ok, x.in_limits = true;
          auto rank = [](const Cand& y) { return y.in_limits && y.step_ok ? 0 : y.in_limits ? 1 : 2; };
          if (rec_b < 0 || rank(x) < rank(rec) || (rank(x) == rank(rec) && x.step < rec.step))
            rec = x, rec_j = j, rec_b = b;
        }
      }
      PathStatus why;
      if (!any_exists)
        why = PathStatus::Unreachable;
      else if (same_sing_inl)
        why = PathStatus::Singularity;
      else if (same_step_only)
        why = same_near ? PathStatus::Singularity : PathStatus::JointStep;
      else if (!any_inl)
        why = PathStatus::JointLimit;
      else if (other_ok || !same_inl)
        why = PathStatus::ConfigurationChange;
      else
        why = PathStatus::JointLimit;
      (void)same_exists;
      r.status[i] = static_cast<std::uint8_t>(why);
      if (max_fail >= 0 && ++fails > max_fail) {
        *pruned = true;
        return r;
      }
      if (rec_b >= 0) {
        store(i, rec.q, rec_j, rec_b, rec.step);
        prev = rec.q;
        prev_spin = rec_j;
        branch = rec_b;
      }
    }
    finish(r);
    return r;
  }

  void finish(PathIkResult& r) const {
    for (std::size_t i = 0; i < n_; ++i)
      if (r.status[i] != 0) {
        r.first_failure = static_cast<long>(i);
        r.reason = static_cast<PathStatus>(r.status[i]);
        std::ostringstream m;
        m << "pose " << i << ": " << reason_text(r.reason);
        if (i > 0 && r.branch[i - 1] >= 0) m << " (following branch " << branch_name(r.branch[i - 1]) << ")";
        r.message = m.str();
        return;
      }
    r.message = "ok";
  }

  const ArmGeometry& g_;
  const double* T_;
  std::size_t n_;
  const PathIkOptions& opt_;
  std::vector<JointLimits> lim_;
  std::vector<std::vector<std::unique_ptr<Entry>>> cache_;
  std::vector<double> spins_, step_;
  std::vector<std::vector<std::size_t>> order_;
  bool has_tool_ = false;
  std::size_t used_ = 0;  // bytes of cache entries made so far
  Eigen::Isometry3d Ti_ = Eigen::Isometry3d::Identity();
};

}  // namespace

PathIkResult path_ik(const RobotModel& model, const ArmGeometry& g, const double* T, std::size_t n,
                     const double* T_tip_tool, const PathIkOptions& opt) {
  if (n == 0) return {};
  PathSolver s(model, g, T, n, T_tip_tool, opt);
  return s.solve();
}

}  // namespace hp6glue
