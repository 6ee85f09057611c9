"""The simulated worker's hand: where the gun is along the bead and how it is held, frame by frame.

:func:`gun_motion` turns a bead path (points and surface normals in the work frame) and a :class:`SkillModel`
into the gun's true motion: lead-in from above, pause, travel with push and work angles steeper and speed
lower in corners, lateral and height wander of the hand, angle wander, pause, lead-out upwards. Angles follow
docs/conventions.md: ``R_W_T = R_W_P @ Ry(travel) @ Rx(work) @ Rz(spin)`` with ``R_W_P = [t, (-n) x t, -n]``.
Every choice is a model (docs/sim.md), seeded through the generator it is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import frames

PHASE_LEAD_IN, PHASE_PAUSE_START, PHASE_TRAVEL, PHASE_PAUSE_END, PHASE_LEAD_OUT = range(5)


@dataclass
class SkillModel:
    """How the worker moves the gun (SI units: m, m/s, rad, s).

    Typical glue beads run at 20-60 mm/s; the push (travel) angle and the work angle get steeper in
    corners while the speed drops; the hand wanders sideways by a few mm.
    """

    speed: float = 0.040
    corner_speed: float = 0.020
    corner_radius: float = 0.030  #: bends this tight or tighter count as full corners
    corner_anticipation: float = 0.015  #: m, the worker slows and tilts this far before a corner (smoothing)
    travel_angle: float = math.radians(10.0)
    corner_travel_angle: float = math.radians(20.0)
    work_angle: float = 0.0
    corner_work_angle: float = math.radians(8.0)
    spin: float = 0.0
    spin_wander: float = math.radians(3.0)
    angle_wander: float = math.radians(1.5)
    lateral_wander: float = 0.002
    height_wander: float = 0.0005
    pause_start: float = 1.0
    pause_end: float = 0.8
    lead_in_height: float = 0.05
    lead_in_time: float = 1.5
    lead_out_height: float = 0.06
    lead_out_time: float = 1.2
    accel_distance: float = 0.008  #: m over which the speed ramps up at the start and down at the end

    @classmethod
    def steady(cls) -> SkillModel:
        """A machine-like worker: no wander (for exact tests)."""
        return cls(spin_wander=0.0, angle_wander=0.0, lateral_wander=0.0, height_wander=0.0)


def _smooth_noise(
    rng: np.random.Generator,
    t: NDArray[np.float64],
    amp: float,
    fmin: float,
    fmax: float,
    dims: int,
    k: int = 6,
) -> NDArray[np.float64]:
    """Band-limited noise: sums of ``k`` sinusoids per dimension, RMS ``amp``; shape (len(t), dims)."""
    out = np.zeros((t.size, dims))
    if amp == 0.0:
        return out
    f = rng.uniform(fmin, fmax, (dims, k))
    ph = rng.uniform(0, 2 * np.pi, (dims, k))
    a = rng.uniform(0.5, 1.0, (dims, k))
    for d in range(dims):
        out[:, d] = (a[d] * np.sin(2 * np.pi * f[d] * t[:, None] + ph[d])).sum(axis=1)
        out[:, d] *= amp / np.sqrt(0.5 * (a[d] ** 2).sum())
    return out


def _gauss_smooth(v: NDArray[np.float64], sigma_samples: float, closed: bool) -> NDArray[np.float64]:
    if sigma_samples <= 0:
        return v
    half = int(np.ceil(3 * sigma_samples))
    kern = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma_samples) ** 2)
    kern /= kern.sum()
    vv = v if v.ndim == 2 else v[:, None]
    pad = np.pad(vv, ((half, half), (0, 0)), mode="wrap" if closed else "edge")
    out = np.column_stack([np.convolve(pad[:, d], kern, mode="valid") for d in range(vv.shape[1])])
    return out if v.ndim == 2 else out[:, 0]


def _rot(axis: str, a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotations by the angles ``a`` (N,) rad about the frame's ``axis`` ("x", "y" or "z"): (N, 3, 3)."""
    e = np.zeros(3)
    e["xyz".index(axis)] = 1.0
    return frames.rotvec_to_matrix(np.outer(np.ravel(a), e))


def _path_geometry(points: NDArray[np.float64], normals: NDArray[np.float64], closed: bool, ds: float):
    """Resample the path uniformly: positions, normals, tangents and curvature on a grid of spacing ``ds``."""
    P = points
    N = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    if closed:
        P = np.vstack([P, P[:1]])
        N = np.vstack([N, N[:1]])
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    P, N = P[keep], N[keep]
    s_in = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    L = float(s_in[-1])
    if L <= 10 * ds:
        raise ValueError(f"points: the path is too short ({L * 1e3:.2f} mm)")
    m = max(int(np.ceil(L / ds)), 2)
    s = np.linspace(0.0, L, m + 1)
    X = np.column_stack([np.interp(s, s_in, P[:, i]) for i in range(3)])
    Nn = np.column_stack([np.interp(s, s_in, N[:, i]) for i in range(3)])
    Nn /= np.linalg.norm(Nn, axis=1, keepdims=True)
    return s, X, Nn, L


@dataclass(frozen=True)
class GunMotion:
    """The gun's true motion, one row per device frame ``k`` (time ``t = k / rate_hz``), work frame, SI units."""

    t: NDArray[np.float64]  #: (F,) s
    phase: NDArray[np.int64]  #: (F,) PHASE_*
    s: NDArray[np.float64]  #: (F,) m along the path
    path_position: NDArray[np.float64]  #: (F, 3) the nominal path point at s
    tip: NDArray[np.float64]  #: (F, 3) the nozzle tip (with the hand's wander)
    R_work_tip: NDArray[np.float64]  #: (F, 3, 3)
    travel: NDArray[np.float64]  #: (F,) rad
    work: NDArray[np.float64]  #: (F,) rad
    spin: NDArray[np.float64]  #: (F,) rad
    speed: NDArray[np.float64]  #: (F,) m/s, the tip's 3D speed
    length: float  #: m, the path's length

    @property
    def T_work_tip(self) -> NDArray[np.float64]:
        """(F, 4, 4) tip poses in the work frame."""
        T = np.zeros((len(self.t), 4, 4))
        T[:, :3, :3] = self.R_work_tip
        T[:, :3, 3] = self.tip
        T[:, 3, 3] = 1
        return T


def _travel_plan(P: NDArray[np.float64], Nrm: NDArray[np.float64], closed: bool, sk: SkillModel, ds: float):
    """The path resampled every ``ds`` with smoothed tangents, its corner factor in [0, 1] (anticipated by
    ``corner_anticipation``) and the time at each grid point of the worker's speed profile."""
    s_g, X_g, N_g, L = _path_geometry(P, Nrm, closed, ds)
    # tangents smoothed over a few mm (the hand does not turn instantly at polyline vertices)
    T_g = np.gradient(X_g, s_g, axis=0)
    T_g = _gauss_smooth(T_g, 0.003 / ds, closed)
    T_g -= (T_g * N_g).sum(1, keepdims=True) * N_g
    T_g /= np.linalg.norm(T_g, axis=1, keepdims=True)
    # curvature -> corner factor in [0, 1], anticipated (smoothed) by corner_anticipation
    dT = np.gradient(T_g, s_g, axis=0)
    kappa = np.linalg.norm(dT, axis=1)
    corner = np.clip(kappa * sk.corner_radius, 0.0, 1.0)
    corner = np.clip(_gauss_smooth(corner, sk.corner_anticipation / ds, closed), 0.0, 1.0)
    v = sk.speed - (sk.speed - sk.corner_speed) * corner
    ramp = 0.15 + 0.85 * np.clip(np.minimum(s_g, L - s_g) / max(sk.accel_distance, 1e-9), 0.0, 1.0) ** 0.5
    v = v * ramp
    t_of_s = np.concatenate([[0.0], np.cumsum(np.diff(s_g) / (0.5 * (v[1:] + v[:-1])))])
    return s_g, X_g, N_g, T_g, corner, t_of_s, L


def gun_motion(
    P: NDArray[np.float64],
    Nrm: NDArray[np.float64],
    closed: bool,
    sk: SkillModel,
    rate_hz: float,
    rng: np.random.Generator,
) -> GunMotion:
    """The worker's gun along the path ``P`` (N, 3) m with normals ``Nrm`` (N, 3), sampled at ``rate_hz``."""
    ds = 0.0005
    s_g, X_g, N_g, T_g, corner, t_of_s, L = _travel_plan(P, Nrm, closed, sk, ds)
    T1 = sk.lead_in_time
    T2 = T1 + sk.pause_start
    T3 = T2 + float(t_of_s[-1])
    T4 = T3 + sk.pause_end
    F = int(np.floor((T4 + sk.lead_out_time) * rate_hz)) + 1
    t = np.arange(F) / rate_hz
    phase = np.select([t < T1, t < T2, t < T3, t < T4], [0, 1, 2, 3], 4).astype(np.int64)
    s = np.clip(np.interp(t - T2, t_of_s, s_g), 0.0, L)
    s[t < T2] = 0.0
    s[t >= T3] = L

    def at(arr: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.column_stack([np.interp(s, s_g, arr[:, i]) for i in range(arr.shape[1])])

    X = at(X_g)
    Nn = at(N_g)
    Nn /= np.linalg.norm(Nn, axis=1, keepdims=True)
    Tt = at(T_g)
    Tt -= (Tt * Nn).sum(1, keepdims=True) * Nn
    Tt /= np.linalg.norm(Tt, axis=1, keepdims=True)
    c = np.interp(s, s_g, corner)
    B = np.cross(Nn, Tt)  # in the surface, left of travel

    # hand: lateral and height wander, lead-in from above, lead-out upwards
    wander = _smooth_noise(rng, t, 1.0, 0.1, 0.8, 2)
    tip = X + B * (sk.lateral_wander * wander[:, :1]) + Nn * (sk.height_wander * wander[:, 1:])
    u_in = np.clip(t / max(T1, 1e-9), 0, 1)
    u_out = np.clip((t - T4) / max(sk.lead_out_time, 1e-9), 0, 1)
    smooth = lambda u: u * u * (3 - 2 * u)  # noqa: E731
    tip += Nn * (sk.lead_in_height * (1 - smooth(u_in)))[:, None] * (phase == 0)[:, None]
    tip += Nn * (sk.lead_out_height * smooth(u_out))[:, None] * (phase == 4)[:, None]

    ang = _smooth_noise(rng, t, 1.0, 0.05, 0.5, 3)
    travel = sk.travel_angle + (sk.corner_travel_angle - sk.travel_angle) * c + sk.angle_wander * ang[:, 0]
    work = sk.work_angle + (sk.corner_work_angle - sk.work_angle) * c + sk.angle_wander * ang[:, 1]
    spin = sk.spin + sk.spin_wander * ang[:, 2]
    R_WP = np.stack([Tt, np.cross(-Nn, Tt), -Nn], axis=2)
    R_WT = R_WP @ _rot("y", travel) @ _rot("x", work) @ _rot("z", spin)
    speed = np.linalg.norm(np.gradient(tip, t, axis=0), axis=1)
    return GunMotion(t, phase, s, X, tip, R_WT, travel, work, spin, speed, L)
