// The SIMD entry of the closed-form IK (ik_hp6_simd.cpp): the instruction sets compiled in and supported
// by this CPU, and one call over a range of poses on the chosen one.
#pragma once

#include <cstddef>
#include <vector>

#include "hp6glue/kinematics.hpp"
#include "kinematics_detail.hpp"

namespace hp6glue::detail {

/// SIMD instruction sets this build has and this CPU runs, widest first (may be empty).
std::vector<IkSimd> ik_simd_targets();

/// Solves poses 0 .. n - 1 on `simd` (Best: the widest available); false if that set is not available
/// (or Scalar), and nothing was written.
bool ik_range_simd(IkSimd simd, const IkLaneConsts& k, const double* T, std::size_t n, const IkOutput& out);

/// The 8 principal branches of n poses given as branch_inputs (9 doubles each) on the widest available
/// set; false if there is none (and nothing was written).
bool ik_branches_simd(const IkLaneConsts& k, const double* in, std::size_t n, IkBranchSet* out);

}  // namespace hp6glue::detail
