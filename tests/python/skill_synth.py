"""Synthetic bead paths and demonstrations with known answers, for the skill and plan tests.

Independent of hp6glue.capture's simulator on purpose: the geometry is analytic (a rounded rectangle on a
cylinder) and the demonstration is built directly from the conventions (docs/conventions.md) with numpy and
SciPy, so a bug in skill.py cannot hide behind the same bug in the generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation


@dataclass
class SynthBeadPath:
    points: np.ndarray
    tangents: np.ndarray
    normals: np.ndarray
    s: np.ndarray
    length: float
    closed: bool = True
    bead: int = 0


def rounded_rectangle(width=0.776, height=0.426, radius=0.06, radius_glass=2.0, step=0.0005, start_frac=0.0):
    """A closed rounded rectangle (x: width, y: height, centred), lifted onto the cylinder
    z = R - sqrt(R^2 - x^2) - sag (axis along y, so the glass bends about y): analytic normals."""
    a, b, r = width / 2 - radius, height / 2 - radius, radius
    # perimeter parameterised by arclength, CCW from the middle of the bottom edge
    segs = [
        ("line", (0, -height / 2), (a, -height / 2)),
        ("arc", (a, -b), -math.pi / 2),
        ("line", (width / 2, -b), (width / 2, b)),
        ("arc", (a, b), 0.0),
        ("line", (a, height / 2), (-a, height / 2)),
        ("arc", (-a, b), math.pi / 2),
        ("line", (-width / 2, b), (-width / 2, -b)),
        ("arc", (-a, -b), math.pi),
        ("line", (-a, -height / 2), (0, -height / 2)),
    ]
    lens = []
    for kind, p0, p1 in segs:
        lens.append(math.dist(p0, p1) if kind == "line" else r * math.pi / 2)
    L = sum(lens)
    s = np.arange(0.0, L, step)
    s = np.mod(s + start_frac * L, L)
    s.sort()
    xy = np.empty((len(s), 2))
    txy = np.empty((len(s), 2))
    edges = np.concatenate([[0], np.cumsum(lens)])
    for k, (kind, p0, p1) in enumerate(segs):
        m = (s >= edges[k]) & (s < edges[k + 1] + (1e-12 if k == len(segs) - 1 else 0))
        u = s[m] - edges[k]
        if kind == "line":
            d = np.subtract(p1, p0) / lens[k]
            xy[m] = np.asarray(p0) + u[:, None] * d
            txy[m] = d
        else:
            ang = p1 + u / r
            xy[m] = np.asarray(p0) + r * np.stack([np.cos(ang), np.sin(ang)], 1)
            txy[m] = np.stack([-np.sin(ang), np.cos(ang)], 1)
    R = radius_glass
    x, y = xy[:, 0], xy[:, 1]
    z = np.sqrt(R * R - x * x) - R  # top of the cylinder at x = 0 is z = 0, bending down
    pts = np.stack([x, y, z], 1)
    n = np.stack([x / R, np.zeros_like(x), (z + R) / R], 1)  # outward normal of the cylinder about (0, y, -R)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    dz = -x / np.sqrt(R * R - x * x)
    t = np.stack([txy[:, 0], txy[:, 1], txy[:, 0] * dz], 1)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    seg = np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1)
    ss = np.concatenate([[0.0], np.cumsum(seg[:-1])])
    return SynthBeadPath(pts, t, n, ss, float(seg.sum()), True)


def frames_P(t, n):
    z = -n
    y = np.cross(z, t)
    return np.stack([t, y, z], axis=2)


def angles_R(work, travel, spin):
    # R_P_T = Ry(travel) Rx(work) Rz(spin), by SciPy's intrinsic sequence "YXZ"
    return Rotation.from_euler("YXZ", np.stack([travel, work, spin], 1)).as_matrix()


@dataclass
class SynthDemo:
    t: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray
    # ground truth
    T_work_source: np.ndarray = field(default=None)
    true_s: np.ndarray = field(default=None)
    true_speed: np.ndarray = field(default=None)
    true_R_work_tcp: np.ndarray = field(default=None)
    true_p_work: np.ndarray = field(default=None)
    bead_mask: np.ndarray = field(default=None)
    work: np.ndarray = field(default=None)
    travel: np.ndarray = field(default=None)
    spin: np.ndarray = field(default=None)


def demonstration(
    path: SynthBeadPath,
    *,
    seed=0,
    rate=240.0,
    v_nominal=0.04,
    standoff=0.003,
    z_bias_max=0.06,
    wander=0.002,
    ori_noise_deg=0.5,
    pause=1.0,
    approach=1.5,
    T_work_source=None,
    reverse=False,
    laps=1.0,
):
    """A worker following ``path``: pause, bead at a speed slowing in corners, pause, lead-out upwards."""
    rng = np.random.default_rng(seed)
    L = path.length
    ps = path.s
    # curvature proxy from the tangent turn rate
    tt = np.vstack([path.tangents, path.tangents[:1]])
    turn = np.linalg.norm(np.diff(tt, axis=0), axis=1) / np.maximum(np.diff(np.append(ps, L)), 1e-9)
    kappa = np.convolve(turn, np.ones(41) / 41, mode="same")
    # speed profile vs arclength: slower in corners
    v_of_s = v_nominal * (1 - 0.4 * np.clip(kappa * 0.06, 0, 1))
    s_end = L * laps
    # integrate time along the path
    sg = np.arange(0.0, s_end, 0.0002)
    vg = np.interp(np.mod(sg, L), ps, v_of_s)
    tg = np.concatenate([[0.0], np.cumsum(np.diff(sg) / vg[:-1])])
    t_bead = tg[-1]
    t_all = np.arange(0.0, approach + pause + t_bead + pause + approach, 1.0 / rate)
    n = len(t_all)
    tb = t_all - approach - pause
    s_t = np.interp(tb, tg, sg, left=0.0, right=s_end)
    bead = (tb >= 0) & (tb <= t_bead)
    sm = np.mod(s_t, L)

    def interp_rows(a):
        return np.stack([np.interp(sm, ps, a[:, k], period=L) for k in range(3)], 1)

    c = interp_rows(path.points)
    tan = interp_rows(path.tangents)
    nor = interp_rows(path.normals)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    nor /= np.linalg.norm(nor, axis=1, keepdims=True)
    tan -= np.sum(tan * nor, 1, keepdims=True) * nor
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    if reverse:
        tan = -tan
    # skill: work/travel vary smoothly, steeper in corners
    kap_t = np.interp(sm, ps, kappa, period=L)
    phase = rng.uniform(0, 2 * np.pi, 3)
    work = np.deg2rad(5 + 8 * np.sin(2 * np.pi * sm / L * 3 + phase[0]) + 10 * np.clip(kap_t * 0.06, 0, 1))
    travel = np.deg2rad(15 + 5 * np.sin(2 * np.pi * sm / L * 2 + phase[1]))
    spin = np.deg2rad(20 + 10 * np.sin(2 * np.pi * sm / L + phase[2]))
    # height: standoff on the bead; approach and lead-out from 80 mm above
    up = np.clip(np.maximum(-tb, tb - t_bead) - pause, 0.0, None) / approach
    height = standoff + 0.08 * np.clip(up, 0, 1)
    lat_dir = np.cross(nor, tan)
    # the hand's lateral wander: stationary, band-limited (about 1 s correlation)
    wander_sig = np.convolve(rng.normal(0, 1, n), np.hanning(241), mode="same")
    wander_sig *= wander / max(np.std(wander_sig), 1e-12)
    p_true = c + height[:, None] * nor + wander_sig[:, None] * lat_dir
    R_WP = frames_P(tan, nor)
    R_WT = R_WP @ angles_R(work, travel, spin)
    if T_work_source is None:
        T_work_source = np.eye(4)
        T_work_source[:3, :3] = Rotation.from_euler(
            "xyz", [180 + rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-180, 180)], degrees=True
        ).as_matrix()
        T_work_source[:3, 3] = rng.uniform(-0.4, 0.4, 3) * [1, 1, 0.3] + [0, 0, 0.3]
    T_sw = np.linalg.inv(T_work_source)
    p_src = p_true @ T_sw[:3, :3].T + T_sw[:3, 3]
    R_src = T_sw[:3, :3] @ R_WT
    # tracker error: z bias growing with distance (quadratic), reaching z_bias_max at the farthest sample
    d = np.linalg.norm(p_src, axis=1)
    p_meas = p_src.copy()
    p_meas[:, 2] += z_bias_max * (d / d.max()) ** 2
    p_meas[:, :2] += rng.normal(0, 0.0003, (n, 2))
    drift = np.cumsum(rng.normal(0, 1, (n, 3)), 0)
    drift = drift / max(np.abs(drift).max(), 1e-12) * np.deg2rad(0.2)
    noise = Rotation.from_rotvec(rng.normal(0, np.deg2rad(ori_noise_deg) / math.sqrt(3), (n, 3)) + drift)
    q = (noise * Rotation.from_matrix(R_src)).as_quat()[:, [3, 0, 1, 2]]
    speed = np.where(bead, np.interp(np.mod(s_t, L), ps, v_of_s), 0.0)
    return SynthDemo(t_all, p_meas, q, T_work_source, s_t, speed, R_WT, p_true, bead, work, travel, spin)
