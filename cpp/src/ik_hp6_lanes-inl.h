// The closed-form HP6 IK written once over "lanes": the same arithmetic runs on one pose (Ops = ScalarOps,
// ik_hp6.cpp) and on 4 or 8 poses per instruction (Ops = HwyOps, one per Highway target, ik_hp6_simd.cpp).
// Every operation is an IEEE-exact one (+ - * / sqrt, min/max, selects) in the same order on both, and both
// files are compiled with -ffp-contract=off, so each SIMD lane gives the scalar result bit for bit: same
// branches found, same branch flags, same joint values. Derivation: ik_hp6.cpp and docs/kinematics.md.
//
// No include guard and no namespace of its own: the including file opens a namespace and includes this
// once per target (Highway's foreach_target re-includes ik_hp6_simd.cpp once per instruction set).
// Ops provides: types V (values) and M (masks), kLanes, set, sqrt, abs, min, max, copysign, neg, sel,
// lt / gt / le, and_ / or_ / not_ / xor_, all / any, load / store, and lanewise(ok, r, a, b, f), which
// replaces lanes where !ok by the scalar f(a, b). IkLaneConsts (kinematics_detail.hpp) holds a call's constants.

#ifndef HP6GLUE_LANES_INLINE
// Inlined into their callers: vectors passed through calls go through the stack.
#define HP6GLUE_LANES_INLINE inline __attribute__((always_inline))
#endif

template <class O>
struct IkLaneBranches {
  typename O::V q[8][6];
  typename O::M exists[8];
  typename O::V sing[8][3];
};

template <class O>
HP6GLUE_LANES_INLINE typename O::V lanes_atan2(typename O::V y, typename O::V x) {
  using V = typename O::V;
  using M = typename O::M;
  // As detail::atan2_fast (kinematics_detail.hpp, which calls this): octant reduction, then Cephes' atan.
  const V ax = O::abs(x), ay = O::abs(y), sum = ax + ay;
  const M ok = O::and_(O::gt(sum, O::set(0.0)), O::lt(sum, O::set(std::numeric_limits<double>::infinity())));
  const V lo = O::min(ax, ay), hi = O::max(ax, ay);
  const M swap = O::gt(ay, ax), mid = O::gt(lo, O::set(0.66) * hi), neg = O::lt(x, O::set(0.0));
  const V zero = O::set(0.0);
  const V shift = O::sel(mid, hi, zero), low = O::sel(mid, lo, zero);
  const V t = (lo - shift) / (hi + low);
  const V z = t * t;
  const V p = ((((O::set(-8.750608600031904122785e-1) * z - O::set(1.615753718733365076637e1)) * z -
                 O::set(7.500855792314704667340e1)) *
                    z -
                O::set(1.228866684490136173410e2)) *
                   z -
               O::set(6.485021904942025371773e1)) *
              z;
  const V q = ((((z + O::set(2.485846490142306297962e1)) * z + O::set(1.650270098316988542046e2)) * z +
                O::set(4.328810604912902668951e2)) *
                   z +
               O::set(4.853903996359136964868e2)) *
                  z +
              O::set(1.945506571482613964425e2);
  const V r = t + t * (p / q);
  // angle = k pi/4 + s r; k = mid ? (neg ? 3 : 1) : swap ? 2 : (neg ? 4 : 0); s = -1 when swap != neg.
  const V sr = O::sel(O::xor_(swap, neg), O::neg(r), r);
  const V khi = O::sel(mid, O::sel(neg, O::set(2.356194490192345), O::set(0.7853981633974483)),
                       O::sel(swap, O::set(1.5707963267948966), O::sel(neg, O::set(3.141592653589793), zero)));
  const V klo = O::sel(mid, O::sel(neg, O::set(9.184850993605148e-17), O::set(3.061616997868383e-17)),
                       O::sel(swap, O::set(6.123233995736766e-17), O::sel(neg, O::set(1.2246467991473532e-16), zero)));
  const V res = O::copysign(khi + (klo + sr), y);
  // Zeros, infinities and NaNs: std::atan2's conventions.
  return O::lanewise(ok, res, y, x, [](double a, double b) { return std::atan2(a, b); });
}

/// Angle wrapped to (-pi, pi], as detail::wrap_pi (IK angles are within one turn of the range; others and
/// NaNs take std::remainder lane by lane).
template <class O>
HP6GLUE_LANES_INLINE typename O::V lanes_wrap_pi(typename O::V a) {
  using V = typename O::V;
  const V pi = O::set(M_PI), two_pi = O::set(2 * M_PI);
  V w = O::sel(O::gt(a, pi), a - two_pi, a);
  w = O::sel(O::le(a, O::neg(pi)), a + two_pi, w);
  const auto ok = O::and_(O::gt(a, O::set(-3 * M_PI)), O::le(a, O::set(3 * M_PI)));
  return O::lanewise(ok, w, a, a, [](double x, double) {
    double r = std::remainder(x, 2 * M_PI);
    if (r <= -M_PI) r += 2 * M_PI;
    return r;
  });
}

// size: lanes_branches is the closed-form solution written once for every SIMD width; ~82 lines, kept whole.
/// The 8 principal branches of the lanes' poses; R0, R1: columns 0 and 1 of R06, c: the wrist centre.
template <class O>
HP6GLUE_LANES_INLINE void lanes_branches(const IkLaneConsts& k, const typename O::V R0[3], const typename O::V R1[3],
                                         const typename O::V c[3], IkLaneBranches<O>& out) {
  using V = typename O::V;
  using M = typename O::M;
  const double kEps = 1e-12;
  const V zero = O::set(0.0), one = O::set(1.0), pi = O::set(M_PI), nan = O::set(std::nan(""));
  const double A2 = k.upper_len, L = k.fore_len;
  const V rho = O::sqrt(c[0] * c[0] + c[1] * c[1]);
  const M far = O::gt(rho, O::set(kEps));
  const V rho_s = O::sel(far, rho, one);
  const V c1 = O::sel(far, c[0] / rho_s, one), s1 = O::sel(far, c[1] / rho_s, zero);
  const V t1f = lanes_atan2<O>(s1, c1);
  for (int sh = 0; sh < 2; ++sh) {
    const V ct1 = sh ? O::neg(c1) : c1, st1 = sh ? O::neg(s1) : s1;
    const V t1 = sh ? t1f + pi : t1f;
    const V x = (sh ? O::neg(rho) : rho) - O::set(k.shx), z = c[2] - O::set(k.shz);
    const V D2 = x * x + z * z;
    V s = (D2 - O::set(A2 * A2) - O::set(L * L)) / O::set(2 * A2 * L);
    const M reach = O::and_(O::gt(D2, zero), O::le(O::abs(s), O::set(1 + 1e-12)));
    s = O::min(O::max(s, O::set(-1.0)), one);
    const V cg_abs = O::sqrt(O::max(zero, one - s * s));
    const V g1 = lanes_atan2<O>(s, cg_abs);  // asin(s), consistent with the (s, cg) pair used for t2
    const V elbow_dist = O::set(M_PI / 2) - O::abs(g1);
    // Rz(t1)^T R06, columns 0 and 1 only (the X-Y-X decomposition never reads column 2).
    const V P00 = ct1 * R0[0] + st1 * R0[1], P01 = ct1 * R1[0] + st1 * R1[1];
    const V P10 = ct1 * R0[1] - st1 * R0[0], P11 = ct1 * R1[1] - st1 * R1[0];
    const V P20 = R0[2], P21 = R1[2];
    for (int el = 0; el < 2; ++el) {
      const int b0 = 4 * sh + 2 * el;
      const V sg = s, cg = el ? O::neg(cg_abs) : cg_abs;
      const V gamma = el ? pi - g1 : g1;
      const V A = O::set(A2) + O::set(L) * sg, B = O::set(L) * cg;
      const V ys = A * x - B * z, xs = B * x + A * z;
      const V t2 = lanes_atan2<O>(ys, xs) - O::set(k.alpha_u);
      const V t3 = O::set(k.psi + k.alpha_u) - gamma;
      // cos / sin of phi = t2 + t3 = t2p - gamma + psi, without trigonometric calls.
      const V nrm = O::sqrt(xs * xs + ys * ys);
      const M pos = O::gt(nrm, zero);
      const V nrm_s = O::sel(pos, nrm, one);
      const V c2p = O::sel(pos, xs / nrm_s, one), s2p = O::sel(pos, ys / nrm_s, zero);
      const V cb = c2p * cg + s2p * sg, sbeta = s2p * cg - c2p * sg;
      const V cp = cb * O::set(k.cos_psi) - sbeta * O::set(k.sin_psi);
      const V sp = sbeta * O::set(k.cos_psi) + cb * O::set(k.sin_psi);
      // M = Ry(phi)^T P, columns 0 and 1 (row 1 of M is row 1 of P)
      const V M00 = cp * P00 - sp * P20, M01 = cp * P01 - sp * P21;
      const V M10 = P10, M11 = P11;
      const V M20 = sp * P00 + cp * P20, M21 = sp * P01 + cp * P21;
      const V sb = O::sqrt(M10 * M10 + M20 * M20);
      const M regular = O::gt(sb, O::set(kEps));
      const V sb_s = O::sel(regular, sb, one);
      V bb = lanes_atan2<O>(sb, M00);
      V a = lanes_atan2<O>(M10, O::neg(M20));
      // t6 from Rx(t6) = Ry(-t5) Rx(-t4) M rather than atan2(M01, M02): near B = 0 those two entries are
      // O(sin B) and t4 + t6 would lose accuracy; the lower-right block stays O(1).
      const V ca = O::neg(M20) / sb_s, sa = M10 / sb_s, cbv = M00;
      const V n11 = ca * M11 + sa * M21;
      const V n21 = sb * M01 + cbv * (O::neg(sa) * M11 + ca * M21);
      V cc = lanes_atan2<O>(n21, n11);
      if (!O::all(regular)) {  // B = 0 or pi: only t4 +- t6 is defined; put it all in t6
        const M up = O::gt(M00, zero);
        const V cs = lanes_atan2<O>(M21, M11);
        bb = O::sel(regular, bb, O::sel(up, zero, pi));
        a = O::sel(regular, a, zero);
        cc = O::sel(regular, cc, O::sel(up, cs, O::neg(cs)));
      }
      const V wrist_dist = O::sel(reach, O::min(O::abs(bb), pi - O::abs(bb)), nan);
      const V qa[3] = {O::set(k.sign[0]) * lanes_wrap_pi<O>(t1), O::set(k.sign[1]) * lanes_wrap_pi<O>(t2),
                       O::set(k.sign[2]) * lanes_wrap_pi<O>(t3)};
      const V th[2][3] = {{a, bb, cc}, {a + pi, O::neg(bb), cc + pi}};
      for (int w = 0; w < 2; ++w) {
        const int b = b0 + w;
        out.exists[b] = reach;
        for (int i = 0; i < 3; ++i) {
          out.q[b][i] = O::sel(reach, qa[i], nan);
          out.q[b][3 + i] = O::sel(reach, O::set(k.sign[3 + i]) * lanes_wrap_pi<O>(th[w][i]), nan);
        }
        out.sing[b][0] = wrist_dist;
        out.sing[b][1] = O::sel(reach, rho, nan);
        out.sing[b][2] = O::sel(reach, elbow_dist, nan);
      }
    }
  }
}

/// Target poses of lanes: T (16 doubles per pose, row-major) of poses first .. first + count - 1 (count <=
/// kLanes; the missing lanes repeat the last pose) -> R06 columns 0 and 1 and the wrist centre.
template <class O>
HP6GLUE_LANES_INLINE void lanes_load_targets(const IkLaneConsts& k, const double* T, std::size_t first,
                                             std::size_t count, typename O::V R0[3], typename O::V R1[3],
                                             typename O::V c[3]) {
  using V = typename O::V;
  constexpr std::size_t Ln = O::kLanes;
  alignas(64) double in[12][Ln];
  for (std::size_t l = 0; l < Ln; ++l) {
    const double* m = T + 16 * (first + (l < count ? l : count - 1));
    for (int e = 0; e < 12; ++e) in[e][l] = m[e];
  }
  V R[3][3], p[3];
  for (int r = 0; r < 3; ++r) {
    for (int j = 0; j < 3; ++j) R[r][j] = O::load(in[4 * r + j]);
    p[r] = O::load(in[4 * r + 3]);
  }
  for (int r = 0; r < 3; ++r) {
    R0[r] = R[r][0] * O::set(k.M[0][0]) + R[r][1] * O::set(k.M[1][0]) + R[r][2] * O::set(k.M[2][0]);
    R1[r] = R[r][0] * O::set(k.M[0][1]) + R[r][1] * O::set(k.M[1][1]) + R[r][2] * O::set(k.M[2][1]);
    c[r] = p[r] + (R[r][0] * O::set(k.v[0]) + R[r][1] * O::set(k.v[1]) + R[r][2] * O::set(k.v[2]));
  }
}

/// Scratch doubles lanes_ik needs for K slots.
inline std::size_t lanes_ik_scratch(std::size_t K, std::size_t lanes) { return (9 * K + 8 * 3 + 1) * lanes; }

/// Closed-form IK of poses first .. first + count - 1 into the IkOutput buffers (slot table of
/// kinematics.hpp: K = 8 * 2^n_turns slots per pose, slot = pose * K + b * 2^n_turns + a). The lanes'
/// results go to `scratch` (lanes_ik_scratch doubles) first, then pose by pose to the outputs, so that each
/// pose's K slots are written contiguously.
template <class O>
void lanes_ik(const IkLaneConsts& k, const double* T, std::size_t first, std::size_t count, const IkOutput& out,
              double* scratch) {
  using V = typename O::V;
  using M = typename O::M;
  constexpr std::size_t Ln = O::kLanes;
  V R0[3], R1[3], c[3];
  lanes_load_targets<O>(k, T, first, count, R0, R1, c);
  IkLaneBranches<O> br;
  lanes_branches<O>(k, R0, R1, c, br);
  const std::size_t A = std::size_t{1} << k.n_turns, K = 8 * A;
  // scratch: per slot q (6 x Ln), margin, exists, valid; then per branch the 3 singularity distances; status
  double* const bslot = scratch;
  double* const bsing = scratch + 9 * K * Ln;
  double* const bstatus = bsing + 8 * 3 * Ln;
  M any_exists = O::lt(O::set(1.0), O::set(0.0)), any_valid = any_exists;
  const V inf = O::set(std::numeric_limits<double>::infinity()), one = O::set(1.0), zero = O::set(0.0);
  const V nan = O::set(std::numeric_limits<double>::quiet_NaN());
  for (std::size_t b = 0; b < 8; ++b) {
    const M e = br.exists[b];
    any_exists = O::or_(any_exists, e);
    for (int i = 0; i < 3; ++i) O::store(br.sing[b][i], bsing + (3 * b + i) * Ln);
    const V ev = O::sel(e, one, zero);
    for (std::size_t a = 0; a < A; ++a) {
      V qs[6];
      for (int i = 0; i < 6; ++i) qs[i] = br.q[b][i];
      for (int j = 0; j < k.n_turns; ++j)
        if (a >> j & 1) {
          V& v = qs[k.turn_joint[j]];
          v = v - O::sel(O::gt(v, zero), O::set(2 * M_PI), O::set(-2 * M_PI));
        }
      V margin = inf;
      for (int i = 0; i < 6; ++i)
        margin = O::min(margin, O::min(qs[i] - O::set(k.lower[i]), O::set(k.upper[i]) - qs[i]));
      margin = O::sel(e, margin, nan);
      const M valid = O::and_(e, O::le(O::set(-kLimitTolerance), margin));
      any_valid = O::or_(any_valid, valid);
      double* slot = bslot + 9 * (b * A + a) * Ln;
      for (int i = 0; i < 6; ++i) O::store(qs[i], slot + i * Ln);
      O::store(margin, slot + 6 * Ln);
      O::store(ev, slot + 7 * Ln);
      O::store(O::sel(valid, one, zero), slot + 8 * Ln);
    }
  }
  O::store(O::sel(any_valid, O::set(double(IkStatus::Ok)),
                  O::sel(any_exists, O::set(double(IkStatus::OutOfLimits)), O::set(double(IkStatus::Unreachable)))),
           bstatus);
  // Pose by pose; local copies of the output pointers (byte stores could alias the IkOutput otherwise).
  double *const oq = out.q, *const om = out.limit_margin, *const ow = out.wrist_sing, *const os = out.shoulder_sing,
                *const oe = out.elbow_sing;
  std::uint8_t *const oex = out.exists, *const ova = out.valid, *const osv = out.solver, *const ost = out.status;
  const auto closed = static_cast<std::uint8_t>(IkSolver::ClosedForm), none = static_cast<std::uint8_t>(IkSolver::None);
  for (std::size_t l = 0; l < count; ++l) {
    const std::size_t base = (first + l) * K;
    if (oq)
      for (std::size_t s = 0; s < K; ++s)
        for (int i = 0; i < 6; ++i) oq[(base + s) * 6 + i] = bslot[(9 * s + i) * Ln + l];
    if (om)
      for (std::size_t s = 0; s < K; ++s) om[base + s] = bslot[(9 * s + 6) * Ln + l];
    if (oex)
      for (std::size_t s = 0; s < K; ++s) oex[base + s] = bslot[(9 * s + 7) * Ln + l] != 0;
    if (ova)
      for (std::size_t s = 0; s < K; ++s) ova[base + s] = bslot[(9 * s + 8) * Ln + l] != 0;
    if (osv)
      for (std::size_t s = 0; s < K; ++s) osv[base + s] = bslot[(9 * s + 7) * Ln + l] != 0 ? closed : none;
    double* const sing_out[3] = {ow, os, oe};
    for (int i = 0; i < 3; ++i)
      if (double* dst = sing_out[i])
        for (std::size_t s = 0; s < K; ++s) dst[base + s] = bsing[(3 * (s / A) + i) * Ln + l];
    if (ost) ost[first + l] = static_cast<std::uint8_t>(bstatus[l]);
  }
}
