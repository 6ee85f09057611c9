"""Static tracker field distortion: the error a LIBERTY adds at each true sensor position.

A :class:`TrackerField` maps true sensor positions ``p`` (N, 3) in the source frame to a position error
``e(p)`` (N, 3, m) and an orientation error ``w(p)`` (N, 3, rotation vector, rad); the tracker reports
``p + e(p)`` and ``exp(w(p)) R``. It is a function of position only, so a path passed twice sees the same
error (as real static distortion does), and it is the sum of three terms:

- a z error of one of several shapes (``z_shape``), growing with the (optionally anisotropic) distance from
  the source, along a direction a few degrees off the source's z axis;
- smooth random bumps (Gaussian radial basis functions) for the x/y distortion and the orientation error;
- a random cubic polynomial (``polynomial`` shape) or a linear orientation gradient over the volume.

:func:`draw_field` draws one at random, scaled over the volume the sensor visits: z error reaching 20-55 mm,
x/y distortion 1-4 mm (plus the z direction's tilt), orientation error 0.2-1.0 deg RMS. These are models
chosen to vary what the world varies (docs/sim.md), not measurements of a real cell.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import frames

__all__ = ["Z_SHAPES", "TrackerField", "draw_field", "field_from_dict"]

Array = NDArray[np.float64]

#: the z error's shapes: g(d) with g(z_distance) = 1 for the plain ones
Z_SHAPES = ("none", "quadratic", "saturating", "power", "anisotropic", "polynomial")


def _monomials(u: Array) -> Array:
    """All monomials of degree 1..3 in the three coordinates of ``u`` (N, 3) -> (N, 19)."""
    x, y, z = u[:, 0], u[:, 1], u[:, 2]
    cols = [x, y, z, x * x, y * y, z * z, x * y, x * z, y * z]
    cols += [x**3, y**3, z**3, x * x * y, x * x * z, y * y * x, y * y * z, z * z * x, z * z * y, x * y * z]
    return np.stack(cols, axis=1)


@dataclass(frozen=True)
class TrackerField:
    """A static, smooth, position-dependent tracker distortion (source frame, SI units).

    Attributes
    ----------
    z_shape : str
        One of :data:`Z_SHAPES`.
    z_amplitude : float
        z error at the distance ``z_distance`` (m); for ``polynomial`` the scale of the cubic term.
    z_distance : float
        Distance scale of the z error (m).
    z_power : float
        Exponent of ``power``/``saturating``/``anisotropic`` shapes.
    z_axes : (3,)
        Anisotropic distance ``|p / z_axes|`` (``anisotropic`` shape).
    z_direction : (3,)
        Unit direction of the z error (near +z of the source).
    poly_centre, poly_scale, poly_coef : (3,), float, (19,)
        The ``polynomial`` shape: ``z_amplitude * poly_coef . monomials((p - centre) / scale)``.
    rbf_centres : (K, 3) m
    rbf_widths : (K,) m
    rbf_position : (K, 3) m
        Position error weight of each bump (its peak value).
    rbf_rotation : (K, 3) rad
        Orientation error (rotation vector) weight of each bump.
    rotation_offset : (3,) rad
    rotation_gradient : (3, 3) rad/m
        Linear orientation error ``offset + G @ (p - poly_centre)``.
    """

    z_shape: str = "none"
    z_amplitude: float = 0.0
    z_distance: float = 1.0
    z_power: float = 2.0
    z_axes: tuple[float, float, float] = (1.0, 1.0, 1.0)
    z_direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    poly_centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    poly_scale: float = 1.0
    poly_coef: tuple[float, ...] = ()
    rbf_centres: tuple[tuple[float, float, float], ...] = ()
    rbf_widths: tuple[float, ...] = ()
    rbf_position: tuple[tuple[float, float, float], ...] = ()
    rbf_rotation: tuple[tuple[float, float, float], ...] = ()
    rotation_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_gradient: tuple[tuple[float, float, float], ...] = ((0.0,) * 3,) * 3

    def __post_init__(self) -> None:
        if self.z_shape not in Z_SHAPES:
            raise ValueError(f"z_shape {self.z_shape!r} is not one of {Z_SHAPES}")

    @classmethod
    def quadratic(cls, z_max: float = 0.060, distance: float = 1.0) -> TrackerField:
        """The paper-like z error ``z_max * min(1, (d / distance)**2)`` alone (the TrackerModel's shape)."""
        return cls(z_shape="quadratic", z_amplitude=z_max, z_distance=distance)

    # ---- evaluation -------------------------------------------------------------------------------
    def z_profile(self, p: Array) -> Array:
        """The z error's magnitude along ``z_direction`` at positions (N, 3) -> (N,), m."""
        d = np.linalg.norm(p, axis=1) / self.z_distance
        s = self.z_shape
        if s == "none":
            return np.zeros(len(p))
        if s == "quadratic":
            g = np.minimum(1.0, d**2)
        elif s == "saturating":
            g = np.tanh(d**self.z_power) / np.tanh(1.0)
        elif s == "power":
            g = d**self.z_power
        elif s == "anisotropic":
            g = np.linalg.norm(p / np.asarray(self.z_axes), axis=1) / self.z_distance
            g = g**self.z_power
        else:
            u = (p - np.asarray(self.poly_centre)) / self.poly_scale
            g = _monomials(u) @ np.asarray(self.poly_coef)
        return self.z_amplitude * g

    def _bumps(self, p: Array) -> Array:
        if not self.rbf_widths:
            return np.zeros((len(p), 0))
        c = np.asarray(self.rbf_centres)
        w = np.asarray(self.rbf_widths)
        d2 = ((p[:, None, :] - c[None]) ** 2).sum(axis=2)
        return np.exp(-0.5 * d2 / w**2)

    def position_error(self, p: ArrayLike) -> Array:
        """Position error (N, 3) m at true source-frame positions ``p`` (N, 3) m."""
        p = np.atleast_2d(np.asarray(p, dtype=np.float64))
        e = self.z_profile(p)[:, None] * np.asarray(self.z_direction)[None]
        B = self._bumps(p)
        if B.shape[1]:
            e = e + B @ np.asarray(self.rbf_position)
        return e

    def rotation_error(self, p: ArrayLike) -> Array:
        """Orientation error (N, 3) as rotation vectors (rad) at true positions ``p`` (N, 3) m."""
        p = np.atleast_2d(np.asarray(p, dtype=np.float64))
        w = (
            np.asarray(self.rotation_offset)
            + (p - np.asarray(self.poly_centre)) @ np.asarray(self.rotation_gradient).T
        )
        B = self._bumps(p)
        if B.shape[1]:
            w = w + B @ np.asarray(self.rbf_rotation)
        return w

    def apply(self, p: ArrayLike, q: ArrayLike) -> tuple[Array, Array]:
        """What the tracker reports for true poses: ``(p + e(p), exp(w(p)) q)``; q (N, 4) w-first."""
        p = np.atleast_2d(np.asarray(p, dtype=np.float64))
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        return p + self.position_error(p), frames.quat_multiply(
            frames.rotvec_to_quat(self.rotation_error(p)), q
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data (lists); :func:`field_from_dict` reads it back."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


def field_from_dict(d: dict[str, Any]) -> TrackerField:
    """The field written by :meth:`TrackerField.to_dict`."""

    def tup(v: Any) -> Any:
        return tuple(tup(x) for x in v) if isinstance(v, list) else v

    return TrackerField(**{k: tup(v) for k, v in d.items()})


def _rbfs(rng: np.random.Generator, volume: Array, k: int) -> tuple[Array, Array]:
    lo, hi = volume.min(axis=0), volume.max(axis=0)
    pad = 0.2 * (hi - lo) + 0.05
    centres = rng.uniform(lo - pad, hi + pad, (k, 3))
    widths = rng.uniform(0.15, 0.40, k)
    return centres, widths


def draw_field(
    rng: np.random.Generator,
    volume: ArrayLike,
    *,
    z_max: tuple[float, float] = (0.020, 0.055),
    xy_max: tuple[float, float] = (0.001, 0.004),
    rotation_rms_deg: tuple[float, float] = (0.2, 1.0),
    z_shape: str | None = None,
) -> TrackerField:
    """A random field, scaled over the positions the sensor visits.

    Parameters
    ----------
    rng : numpy Generator
    volume : (M, 3) m
        True sensor positions (source frame) that span the working volume (the scaling's reference).
    z_max : (lo, hi) m
        Range of the z error's largest value over the volume.
    xy_max : (lo, hi) m
        Range of the x/y bumps' largest value over the volume (the z direction's tilt of <= 3 deg adds to it).
    rotation_rms_deg : (lo, hi)
        Range of the orientation error's RMS magnitude over the volume.
    z_shape : str, optional
        One of :data:`Z_SHAPES` other than ``none`` (default: drawn).
    """
    V = np.asarray(volume, dtype=np.float64)
    shape = z_shape or str(rng.choice(Z_SHAPES[1:]))
    d_far = float(np.linalg.norm(V, axis=1).max())
    tilt = np.radians(rng.uniform(0.0, 3.0))
    az = rng.uniform(0, 2 * np.pi)
    zdir = (np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt))
    centre = V.mean(axis=0)
    scale = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) / 2 + 1e-3
    base: dict[str, Any] = dict(
        z_shape=shape,
        z_amplitude=1.0,
        z_distance=d_far * rng.uniform(0.8, 1.3),
        z_power=float(rng.uniform(1.3, 3.0)),
        z_axes=tuple(float(a) for a in rng.uniform(0.7, 1.3, 3)),
        z_direction=tuple(float(a) for a in zdir),
        poly_centre=tuple(float(a) for a in centre),
        poly_scale=scale,
        poly_coef=tuple(float(a) for a in rng.normal(0, 1, 19) * np.repeat([1.0, 0.6, 0.35], [3, 6, 10])),
    )
    g = TrackerField(**base).z_profile(V)
    if shape == "polynomial":  # shift so that the error vanishes near the source side of the volume
        base["poly_coef"] = tuple(np.asarray(base["poly_coef"]) * np.sign(g.mean() or 1.0))
        g = TrackerField(**base).z_profile(V)
        g = g - g.min()
    base["z_amplitude"] = rng.uniform(*z_max) / max(float(np.abs(g).max()), 1e-9)
    k = int(rng.integers(4, 9))
    centres, widths = _rbfs(rng, V, k)
    bumps = TrackerField(rbf_centres=tuple(map(tuple, centres)), rbf_widths=tuple(widths))._bumps(V)
    pos = rng.normal(0, 1, (k, 3)) * [1.0, 1.0, 0.5]
    e = bumps @ pos
    pos *= rng.uniform(*xy_max) / max(float(np.abs(e[:, :2]).max()), 1e-9)
    rot = rng.normal(0, 1, (k, 3))
    grad = rng.normal(0, 1, (3, 3)) / scale
    off = rng.normal(0, 1, 3) * 0.3
    w = off + (V - centre) @ grad.T + bumps @ rot
    s = np.radians(rng.uniform(*rotation_rms_deg)) / max(float(np.sqrt((w**2).sum(1).mean())), 1e-12)
    f = TrackerField(
        **base,
        rbf_centres=tuple(_xyz(c) for c in centres),
        rbf_widths=tuple(float(a) for a in widths),
        rbf_position=tuple(_xyz(r) for r in pos),
        rbf_rotation=tuple(_xyz(r) for r in rot * s),
        rotation_offset=_xyz(off * s),
        rotation_gradient=tuple(_xyz(r) for r in grad * s),
    )
    if shape == "polynomial":
        f = _with_z_floor(f, V)
    return f


def _xyz(v: ArrayLike) -> tuple[float, float, float]:
    """A 3-vector as a tuple of floats (the field's tuple fields)."""
    x, y, z = (float(a) for a in np.asarray(v, dtype=np.float64))
    return x, y, z


def _with_z_floor(f: TrackerField, V: Array) -> TrackerField:
    """The polynomial z shape shifted by a constant so its smallest value over the volume is 0 (as if it grew
    from the source side); the constant goes into a position bump that covers everything (width 100 m)."""
    zmin = float(f.z_profile(V).min())
    zd = np.asarray(f.z_direction)
    return TrackerField(
        **{
            **asdict(f),
            "rbf_centres": (*f.rbf_centres, (0.0, 0.0, 0.0)),
            "rbf_widths": (*f.rbf_widths, 100.0),
            "rbf_position": f.rbf_position + tuple([tuple(float(a) for a in -zmin * zd)]),
            "rbf_rotation": (*f.rbf_rotation, (0.0, 0.0, 0.0)),
        }
    )
