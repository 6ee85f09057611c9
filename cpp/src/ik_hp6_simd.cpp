// SIMD builds of the closed-form IK (ik_hp6_lanes-inl.h): Google Highway compiles this file once per
// instruction set, AVX2 (4 poses per instruction) and AVX-512 (8 poses), each with its target attributes,
// and ik_range_simd picks the widest the CPU runs at run time. The lane code is the scalar path's own
// (same operations, same order, no FMA contraction), so every lane's result equals the scalar result.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "ik_hp6_simd.cpp"
// Only the two instruction sets worth the code: SSE4 gains little over the scalar path on doubles,
// and AVX3_DL adds integer operations only.
#include <hwy/detect_targets.h>
#ifndef HWY_DISABLED_TARGETS
#define HWY_DISABLED_TARGETS (HWY_SSSE3 | HWY_SSE4 | HWY_AVX3_DL)
#endif
#include <hwy/foreach_target.h>  // IWYU pragma: keep
// foreach_target.h must come first.
#include <hwy/highway.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "hp6glue/kinematics.hpp"
#include "ik_hp6_simd.hpp"
#include "kinematics_detail.hpp"

HWY_BEFORE_NAMESPACE();
namespace hp6glue::detail::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

/// The lane operations on Highway vectors of doubles (the whole register: 4 or 8 lanes).
struct HwyOps {
  using D = hn::ScalableTag<double>;
  using V = hn::Vec<D>;
  using M = hn::Mask<D>;
  static constexpr std::size_t kLanes = HWY_LANES(double);
  static V set(double x) { return hn::Set(D(), x); }
  static V load(const double* p) { return hn::Load(D(), p); }
  static void store(V v, double* p) { hn::Store(v, D(), p); }
  static V sqrt(V x) { return hn::Sqrt(x); }
  static V abs(V x) { return hn::Abs(x); }
  static V min(V a, V b) { return hn::Min(a, b); }
  static V max(V a, V b) { return hn::Max(a, b); }
  static V copysign(V m, V s) { return hn::CopySign(m, s); }
  static V neg(V x) { return hn::Neg(x); }
  static V sel(M m, V a, V b) { return hn::IfThenElse(m, a, b); }
  static M lt(V a, V b) { return a < b; }
  static M gt(V a, V b) { return a > b; }
  static M le(V a, V b) { return a <= b; }
  static M and_(M a, M b) { return hn::And(a, b); }
  static M or_(M a, M b) { return hn::Or(a, b); }
  static M xor_(M a, M b) { return hn::Xor(a, b); }
  static bool all(M m) { return hn::AllTrue(D(), m); }
  template <class F>
  static V lanewise(M ok, V r, V a, V b, F f) {
    if (hn::AllTrue(D(), ok)) return r;
    alignas(64) double rv[kLanes], av[kLanes], bv[kLanes], okv[kLanes];
    hn::Store(r, D(), rv);
    hn::Store(a, D(), av);
    hn::Store(b, D(), bv);
    hn::Store(hn::IfThenElseZero(ok, hn::Set(D(), 1.0)), D(), okv);
    for (std::size_t l = 0; l < kLanes; ++l)
      if (okv[l] == 0) rv[l] = f(av[l], bv[l]);
    return hn::Load(D(), rv);
  }
};

#include "ik_hp6_lanes-inl.h"

void IkRange(const IkLaneConsts& k, const double* T, std::size_t n, const IkOutput& out) {
  constexpr std::size_t Ln = HwyOps::kLanes;
  const std::size_t K = std::size_t{8} << k.n_turns;
  // 64-byte aligned scratch (aligned vector stores), from the standard library rather than libhwy
  std::vector<double> buf(lanes_ik_scratch(K, Ln) + 8);
  double* scratch = buf.data();
  while (reinterpret_cast<std::uintptr_t>(scratch) % 64) ++scratch;
  for (std::size_t i = 0; i < n; i += Ln) lanes_ik<HwyOps>(k, T, i, std::min(Ln, n - i), out, scratch);
}

void BranchesRange(const IkLaneConsts& k, const double* in, std::size_t n, IkBranchSet* out) {
  using V = HwyOps::V;
  constexpr std::size_t Ln = HwyOps::kLanes;
  alignas(64) double lanes[9][Ln], tmp[Ln];
  for (std::size_t i = 0; i < n; i += Ln) {
    const std::size_t count = std::min(Ln, n - i);
    for (std::size_t l = 0; l < Ln; ++l)
      for (int e = 0; e < 9; ++e) lanes[e][l] = in[9 * (i + (l < count ? l : count - 1)) + e];
    V R0[3], R1[3], c[3];
    for (int r = 0; r < 3; ++r) {
      R0[r] = HwyOps::load(lanes[r]);
      R1[r] = HwyOps::load(lanes[3 + r]);
      c[r] = HwyOps::load(lanes[6 + r]);
    }
    IkLaneBranches<HwyOps> br;
    lanes_branches<HwyOps>(k, R0, R1, c, br);
    for (int b = 0; b < 8; ++b) {
      HwyOps::store(HwyOps::sel(br.exists[b], HwyOps::set(1.0), HwyOps::set(0.0)), tmp);
      for (std::size_t l = 0; l < count; ++l) out[i + l].exists[b] = tmp[l] != 0;
      for (int j = 0; j < 6; ++j) {
        HwyOps::store(br.q[b][j], tmp);
        for (std::size_t l = 0; l < count; ++l) out[i + l].q[b][j] = tmp[l];
      }
      for (int j = 0; j < 3; ++j) {
        HwyOps::store(br.sing[b][j], tmp);
        for (std::size_t l = 0; l < count; ++l) out[i + l].sing[b][j] = tmp[l];
      }
    }
  }
}

/// This instruction set's entry points, for the dispatch below.
struct Target {
  static constexpr auto ik = &IkRange;
  static constexpr auto branches = &BranchesRange;
};

}  // namespace hp6glue::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace hp6glue::detail {

// The CPU check is the compiler's (CPUID and the OS's register state), not libhwy's, so that Highway is
// used as headers only and the library and wheel need no libhwy at run time. The feature lists are those
// of Highway's AVX2 and AVX3 targets.
std::vector<IkSimd> ik_simd_targets() {
  std::vector<IkSimd> out;
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
  __builtin_cpu_init();
  const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi2") &&
                    __builtin_cpu_supports("f16c");
  const bool avx3 = avx2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                    __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw");
#if HWY_TARGETS & HWY_AVX3
  if (avx3) out.push_back(IkSimd::Avx512);
#endif
#if HWY_TARGETS & HWY_AVX2
  if (avx2) out.push_back(IkSimd::Avx2);
#endif
  (void)avx3;
  (void)avx2;
#endif
  return out;
}

namespace {

/// Calls f(N_<set>::Target{}) for the instruction set `simd` (Best: the widest available); false if this
/// build or CPU does not have it.
template <class F>
bool dispatch(IkSimd simd, F&& f) {
  static const std::vector<IkSimd> available = ik_simd_targets();
  if (simd == IkSimd::Best) {
    if (available.empty()) return false;
    simd = available.front();
  }
  if (std::find(available.begin(), available.end(), simd) == available.end()) return false;
  switch (simd) {
#if HWY_TARGETS & HWY_AVX3
    case IkSimd::Avx512:
      f(N_AVX3::Target{});
      return true;
#endif
#if HWY_TARGETS & HWY_AVX2
    case IkSimd::Avx2:
      f(N_AVX2::Target{});
      return true;
#endif
    default:
      return false;
  }
}

}  // namespace

bool ik_range_simd(IkSimd simd, const IkLaneConsts& k, const double* T, std::size_t n, const IkOutput& out) {
  return dispatch(simd, [&](auto target) { decltype(target)::ik(k, T, n, out); });
}

bool ik_branches_simd(const IkLaneConsts& k, const double* in, std::size_t n, IkBranchSet* out) {
  return dispatch(IkSimd::Best, [&](auto target) { decltype(target)::branches(k, in, n, out); });
}

}  // namespace hp6glue::detail
#endif  // HWY_ONCE
