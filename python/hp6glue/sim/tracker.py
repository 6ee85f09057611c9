"""What the simulated LIBERTY reports for true sensor poses: its own error model (:class:`TrackerModel`), an
optional static field on top (:class:`~hp6glue.sim.field.TrackerField`), and the host's dirt (dropouts,
repeated rows, hemisphere flips, out-of-map codes). Every choice is a model (docs/sim.md, docs/capture.md),
seeded through the generator it is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import frames
from ..capture.writers import TrackerFrames, bursty_host_time
from .field import TrackerField
from .worker import _smooth_noise


@dataclass
class TrackerModel:
    """The tracker's errors (SI units). Defaults follow the reference and the paper.

    Position: the paper's cell, z error growing with the source-sensor distance up to ~60 mm, small x/y
    errors. Orientation: 0.5 deg RMS per axis of slow error (0.87 deg for the rotation, maxima ~2-2.6 deg over
    a bead) plus 0.2 deg white noise: the low end of the paper's 1-5 deg captured-orientation error, near
    the FASTRAK study's < 1.2 deg within 1.2 m after calibration. :meth:`datasheet` is a tracker at the
    LIBERTY's specified accuracy (0.15 deg RMS static), rounded up. docs/capture.md gives the sources and
    docs/skill-and-planning.md what each level does to the program.

    Attributes
    ----------
    z_error_max : float
        z error (source frame) reached at ``z_error_distance`` and beyond, m (the paper: up to ~60 mm).
    z_error_distance : float
        Source-sensor distance at which the z error saturates, m; the error grows with the distance squared.
    xy_bias : (2,) m
    position_noise : float
        White noise per axis, m (1 sigma).
    orientation_noise : float
        White orientation noise, rad (1 sigma per axis).
    orientation_drift : float
        Slow orientation error, RMS per axis, rad (periods 5-30 s): for a sensor moving along a bead this
        stands in for the field distortion it passes through.
    dropout_rate : float
        Dropout events per second; each loses 1..``dropout_max_frames`` consecutive frames.
    repeat_fraction : float
        Fraction of frames the host writes twice.
    hemisphere : (3,) or None
        If set, the tracker reports positions with ``p . hemisphere < 0`` mirrored (no hemisphere tracking).
    out_of_map_distance : float
        Beyond this distance the device sets the out-of-map error byte (``'u'``), m.
    """

    z_error_max: float = 0.060
    z_error_distance: float = 1.0
    xy_bias: tuple[float, float] = (0.002, -0.0015)
    position_noise: float = 0.0002
    orientation_noise: float = float(np.radians(0.2))
    orientation_drift: float = float(np.radians(0.5))
    dropout_rate: float = 0.1
    dropout_max_frames: int = 6
    repeat_fraction: float = 0.02
    hemisphere: tuple[float, float, float] | None = None
    out_of_map_distance: float = float("inf")

    @classmethod
    def datasheet(cls) -> TrackerModel:
        """A tracker at the LIBERTY's specified orientation accuracy (0.15 deg RMS static), rounded up:
        0.1 deg RMS per axis of slow error (0.17 deg for the rotation), 0.05 deg white noise (the corpus's
        still sensors jitter by <= 0.02 deg); positions as the default."""
        return cls(orientation_noise=float(np.radians(0.05)), orientation_drift=float(np.radians(0.1)))

    @classmethod
    def noise_only(cls) -> TrackerModel:
        """White noise at the LIBERTY's datasheet level (0.1 mm, 0.03 deg per axis) and the usual dirt, no
        systematic error: the tracker of a world whose distortion is a :class:`~hp6glue.sim.field.TrackerField`."""
        return cls(
            z_error_max=0.0,
            xy_bias=(0.0, 0.0),
            position_noise=0.0001,
            orientation_noise=float(np.radians(0.03)),
            orientation_drift=0.0,
        )

    @classmethod
    def ideal(cls) -> TrackerModel:
        """A perfect tracker: no error, no dirt."""
        return cls(
            z_error_max=0.0,
            xy_bias=(0.0, 0.0),
            position_noise=0.0,
            orientation_noise=0.0,
            orientation_drift=0.0,
            dropout_rate=0.0,
            repeat_fraction=0.0,
        )


def _sensor_reading(
    p: NDArray[np.float64],
    q: NDArray[np.float64],
    t: NDArray[np.float64],
    tr: TrackerModel,
    field: TrackerField | None,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.uint8]]:
    """One sensor's reported positions (F, 3), quaternions (F, 4) and error bytes (F,) for its true poses."""
    d = np.linalg.norm(p, axis=1)
    e = np.zeros((len(p), 3))
    e[:, 0] = tr.xy_bias[0]
    e[:, 1] = tr.xy_bias[1]
    e[:, 2] = tr.z_error_max * np.minimum(1.0, (d / tr.z_error_distance) ** 2)
    e += rng.normal(0.0, 1.0, (len(p), 3)) * tr.position_noise
    rv = rng.normal(0.0, 1.0, (len(p), 3)) * tr.orientation_noise
    rv += _smooth_noise(rng, t, tr.orientation_drift, 1 / 30, 1 / 5, 3)
    if field is not None:  # static distortion at the true position, then the noise on top
        e += field.position_error(p)
        q = frames.quat_multiply(frames.rotvec_to_quat(field.rotation_error(p)), q)
    if tr.orientation_noise or tr.orientation_drift:
        q = frames.quat_multiply(frames.rotvec_to_quat(rv), q)
    err = np.zeros(len(p), dtype=np.uint8)
    err[d > tr.out_of_map_distance] = ord("u")
    return p + e, q, err


def tracker_readings(
    true_position: NDArray[np.float64],
    true_quaternion: NDArray[np.float64],
    sensors: tuple[int, ...],
    tr: TrackerModel,
    rng: np.random.Generator,
    *,
    rate_hz: float,
    field: TrackerField | None = None,
    host_time_start: float = 1.7e9,
    seed: int = 0,
) -> tuple[TrackerFrames, NDArray[np.bool_]]:
    """What the tracker reports for true sensor poses (S, F, 3) / (S, F, 4) (source frame, one row per device
    frame): the reported frames and, per sensor and frame kept, whether it was mirrored (S, K)."""
    S, F = true_position.shape[:2]
    t = np.arange(F) / rate_hz
    mp = np.empty_like(true_position)
    mq = np.empty_like(true_quaternion)
    err = np.zeros((S, F), dtype=np.uint8)
    for k in range(S):
        mp[k], mq[k], err[k] = _sensor_reading(true_position[k], true_quaternion[k], t, tr, field, rng)
    mirrored = np.zeros((S, F), dtype=bool)
    if tr.hemisphere is not None:
        h = np.asarray(tr.hemisphere, dtype=np.float64)
        mirrored = (mp @ h) < 0
        mp[mirrored] *= -1.0
    # dropouts (whole frames: the host misses a record) and repeated rows
    keep = np.ones(F, dtype=bool)
    n_drop = rng.poisson(tr.dropout_rate * F / rate_hz) if tr.dropout_rate > 0 else 0
    for start in rng.integers(1, max(F - 1, 2), n_drop):
        keep[start : start + rng.integers(1, tr.dropout_max_frames + 1)] = False
    keep[0] = keep[-1] = True
    repeat = np.asarray(rng.random(F) < tr.repeat_fraction, dtype=np.int64)
    kf = np.flatnonzero(keep)
    rep = TrackerFrames(
        frame=kf.astype(np.int64),
        sensors=sensors,
        position=mp[:, kf],
        quaternion=mq[:, kf],
        error_code=err[:, kf],
        repeat=repeat[kf],
        rate_hz=float(rate_hz),
        host_time=bursty_host_time(t[kf], start=host_time_start, seed=seed),
    )
    return rep, mirrored[:, kf]
