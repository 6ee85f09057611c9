"""The robot measures the tracker: ``T_base_source``, ``T_flange_sensor`` and a smooth field correction.

The robot carries the sensor through the planned poses of CALIB.JBI (:mod:`hp6glue.calibrate.tracker_plan`),
holding each still. :func:`solve_tracker_field` finds the holds (:mod:`hp6glue.calibrate.holds`), then solves
the robot-world/hand-eye problem ``T_source_sensor_i = inv(T_base_source) T_base_flange_i T_flange_sensor``
together with a correction ``c(p)`` of the measured position and orientation over the sensor's position
(:mod:`hp6glue.calibrate.field_model`): the correction's coefficients are a linear, penalised fit for given
frames (variable projection), the 12 frame parameters a robust (soft-L1) nonlinear least squares. The model
kind is chosen by held-out error; every 5th pose is held out to report the residuals before/after.

Gauge: a constant position correction is a shift of the source and a constant orientation correction its
rotation, so the correction has zero mean over the holds; ``T_base_source`` is the source pose in which the
tracker's error averages to zero over the calibrated volume (docs/sim.md).

:class:`FieldCalibration` is the result (JSON, metres); :meth:`FieldCalibration.correct` applies it to samples.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from .. import frames
from .._arrays import as_finite
from ..errors import InputError
from .calibration import read_json_object, write_json
from .field_model import FieldModel, choose_model, fit_coefficients
from .holds import HoldPose, find_holds, hold_means, hold_poses, match_holds

__all__ = ["FieldCalibration", "cell_fingerprint", "solve_tracker_field"]

Array = NDArray[np.float64]

SIGMA_P = 0.0005  #: m, scale of a position residual in the robust loss
ROT_SCALE = 0.3  #: m per rad: orientation residuals are weighed as position residuals of this lever
MIN_POSES = 30
#: The farthest a pose, mount or source may place anything from its frame's origin in the calibration's files
#: (m): no robot cell is larger, and sums of squares of such values stay finite in the solve.
MAX_DISTANCE_M = 100.0


def cell_fingerprint(cell: Any) -> str:
    """A short hash of what a calibration depends on: the robot base, the tool and the work piece's pose."""
    import hashlib

    parts = [cell.robot.T_world_base, cell.tool.T_flange_tcp, cell.workpiece.T_world_work]
    h = hashlib.sha256(b"".join(np.round(np.asarray(p, float), 6).tobytes() for p in parts))
    return h.hexdigest()[:12]


@dataclass
class FieldCalibration:
    """A robot-measured tracker calibration (metres, radians).

    Attributes
    ----------
    T_base_source : (4, 4)
        The tracker source in the robot base frame (in the zero-mean gauge, see the module docstring).
    T_flange_sensor : (4, 4)
        The sensor on the flange during the calibration run.
    model : FieldModel
        The correction over the measured sensor position (source frame).
    sigma_translation, sigma_rotation : float
        1-sigma uncertainty of ``T_base_source`` (m, rad): the largest axis of its covariance, inflated by
        the held-out residual.
    covariance : (6, 6) or None
        That covariance: base-frame rotation vector (rad), translation (m).
    cell : dict
        ``name`` and ``fingerprint`` of the cell it was made in.
    report : dict
        Held-out residuals before/after per axis, where they are worst, the poses used, every problem found.
    """

    T_base_source: Array
    T_flange_sensor: Array
    model: FieldModel
    sigma_translation: float
    sigma_rotation: float
    cell: dict[str, Any] = field(default_factory=dict)
    report: dict[str, Any] = field(default_factory=dict)
    covariance: Array | None = None

    def registration_prior(self, cell: Any) -> tuple[Array, Array]:
        """``(T_work_source (4, 4), covariance (6, 6))`` for the work piece's registration: ``T_work_source =
        exp(xi) T`` with ``xi`` (work-frame rotation vector rad, translation m) of that covariance (the
        calibration's, rotated from the base frame into the work frame)."""
        T = self.T_work_source(cell)
        C = self.covariance if self.covariance is not None else np.diag(
            [self.sigma_rotation**2] * 3 + [self.sigma_translation**2] * 3)  # fmt: skip
        R = np.linalg.inv(cell.T_base_work)[:3, :3]
        A = np.zeros((6, 6))
        A[:3, :3] = A[3:, 3:] = R
        return T, A @ C @ A.T

    def correct(self, position: Array, quaternion: Array) -> tuple[Array, Array, NDArray[np.bool_]]:
        """Corrected samples: ``(p + c_p(p), exp(c_R(p)) q, outside)`` for positions (N, 3) m and
        quaternions (N, 4) in the source frame; ``outside`` marks samples beyond the calibrated box (+20 mm),
        where the correction is held at the box's edge."""
        p = np.asarray(position, dtype=np.float64)
        q = np.asarray(quaternion, dtype=np.float64)
        dp, dr = self.model.correction(p)
        qc = frames.quat_continuous(frames.quat_multiply(frames.rotvec_to_quat(dr), q))
        return p + dp, qc, ~self.model.inside(p, 0.02)

    def correct_demonstration(self, demo: Any) -> tuple[Any, int]:
        """A copy of a :class:`~hp6glue.capture.Demonstration` with every sample corrected, and how many
        samples lay outside the calibrated volume."""
        import dataclasses

        ok = np.isfinite(demo.position).all(axis=1)
        p, q = demo.position.copy(), demo.quaternion.copy()
        p[ok], q[ok], outside = self.correct(demo.position[ok], demo.quaternion[ok])
        return dataclasses.replace(demo, position=p, quaternion=q), int(outside.sum())

    def T_work_source(self, cell: Any) -> Array:
        """``T_work_source`` in ``cell``: ``inv(T_base_work) @ T_base_source``."""
        return np.linalg.inv(cell.T_base_work) @ self.T_base_source

    def to_dict(self) -> dict[str, Any]:
        return {
            "what": "hp6glue tracker field calibration (metres, radians; T_a_b maps points in b into a)",
            "T_base_source": self.T_base_source.tolist(),
            "T_flange_sensor": self.T_flange_sensor.tolist(),
            "sigma_translation_m": self.sigma_translation,
            "sigma_rotation_rad": self.sigma_rotation,
            "covariance": None if self.covariance is None else np.asarray(self.covariance).tolist(),
            "cell": self.cell,
            "model": self.model.to_dict(),
            "report": self.report,
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        write_json(path, self.to_dict(), indent=1)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> FieldCalibration:
        """Read a tracker-cal.json (missing file or bad content -> InputError naming it)."""
        p = Path(path)
        d = read_json_object(p)
        try:
            T_bs = as_finite(d["T_base_source"], (4, 4), "T_base_source", MAX_DISTANCE_M)
            T_fs = as_finite(d["T_flange_sensor"], (4, 4), "T_flange_sensor", MAX_DISTANCE_M)
            frames.check_transform(T_bs, "T_base_source")
            frames.check_transform(T_fs, "T_flange_sensor")
            model = FieldModel.from_dict(d["model"])
            if model.coef is None:
                raise ValueError("model: no coefficients")
            sigma = [float(as_finite(d[k], (), k)) for k in ("sigma_translation_m", "sigma_rotation_rad")]
            if min(sigma) < 0.0:
                raise ValueError(f"sigma_translation_m, sigma_rotation_rad: must be >= 0, got {sigma}")
            cov = None if d.get("covariance") is None else as_finite(d["covariance"], (6, 6), "covariance")
            cell, report = d.get("cell", {}), d.get("report", {})
            if not isinstance(cell, dict) or not isinstance(report, dict):
                raise ValueError("cell and report: must be objects")
            return cls(T_bs, T_fs, model, sigma[0], sigma[1], dict(cell), dict(report), cov)
        except (ValueError, KeyError, TypeError, OverflowError) as exc:
            raise InputError(f"not a tracker field calibration: {_reason(exc)}", path=p) from None


def _reason(exc: Exception) -> str:
    """A reader's message for ``exc``: a missing key is named as such."""
    return f"no {exc} key" if isinstance(exc, KeyError) else str(exc)


# ---- the solve ------------------------------------------------------------------------------------------


def _exp(w: Array) -> Array:
    return frames.rotvec_to_matrix(w)


def _transform(R0: Array, t0: Array, x: Array) -> Array:
    return frames.make_transform(_exp(x[:3]) @ R0, t0 + x[3:6])


@dataclass
class _Problem:
    """The holds and the frames' starting point; ``x`` (12,) = (dR_bs, dt_bs, dR_fs, dt_fs)."""

    T_BE: Array  # (N, 4, 4) planned flange poses
    p_m: Array  # (N, 3) measured positions
    R_m: Array  # (N, 3, 3) measured orientations
    T_bs0: Array
    T_fs0: Array

    def frames_of(self, x: Array) -> tuple[Array, Array]:
        return (_transform(self.T_bs0[:3, :3], self.T_bs0[:3, 3], x[:6]),
                _transform(self.T_fs0[:3, :3], self.T_fs0[:3, 3], x[6:]))  # fmt: skip

    def targets(self, x: Array) -> Array:
        """(N, 6): predicted minus measured position (m) and the rotation vector taking the measured
        orientation to the predicted one (rad): what the correction must add."""
        T_bs, T_fs = self.frames_of(x)
        T = frames.invert(T_bs) @ self.T_BE @ T_fs
        dr = frames.matrix_to_rotvec(T[:, :3, :3] @ np.transpose(self.R_m, (0, 2, 1)))
        return np.concatenate([T[:, :3, 3] - self.p_m, dr], axis=1)


def _scaled(r: Array) -> Array:
    return np.concatenate([r[:, :3], ROT_SCALE * r[:, 3:]], axis=1) / SIGMA_P


def _fit_frames(prob: _Problem, model: FieldModel, w: Array, x0: Array) -> tuple[Array, Array, Array]:
    """Robust fit of the 12 frame parameters with the field's coefficients projected out.
    Returns (x, coefficients, residuals (N, 6))."""
    B = model.raw_basis(prob.p_m)
    mean = (B * w[:, None]).sum(0) / w.sum()
    Bc = B - mean
    sw = np.sqrt(w)[:, None]
    # the coefficients are linear in the targets: residual = (Bc H - I) Y, H computed once
    H = fit_coefficients(model, Bc, np.eye(len(w)), w)
    Q = Bc @ H - np.eye(len(w))

    def resid(x: Array) -> Array:
        return (_scaled(Q @ prob.targets(x)) * sw).ravel()

    sol = least_squares(resid, x0, loss="soft_l1", f_scale=1.0, x_scale=0.01, max_nfev=200)
    Y = prob.targets(sol.x)
    c = fit_coefficients(model, Bc, Y, w)
    model.column_mean, model.coef = mean, c
    return sol.x, c, Bc @ c - Y


def _kabsch(a: Array, b: Array) -> Array:
    """T with ``b ~ T a`` (points (N, 3))."""
    ca, cb = a.mean(0), b.mean(0)
    U, _, Vt = np.linalg.svd((a - ca).T @ (b - cb))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return frames.make_transform(R, cb - R @ ca)


def _axis_rms(r: Array) -> dict[str, list[float]]:
    return {"position_mm": (np.sqrt(np.mean(r[:, :3] ** 2, axis=0)) * 1e3).tolist(),
            "rotation_deg": np.degrees(np.sqrt(np.mean(r[:, 3:] ** 2, axis=0))).tolist(),
            "position_rms_mm": float(np.sqrt(np.mean(np.sum(r[:, :3] ** 2, 1))) * 1e3),
            "rotation_rms_deg": float(np.degrees(np.sqrt(np.mean(np.sum(r[:, 3:] ** 2, 1)))))}  # fmt: skip


def _solve_all(prob: _Problem, w: Array, lo: Array, hi: Array) -> tuple[Array, FieldModel, Array, list]:
    """Frames with a provisional cubic, the model chosen by K-fold held-out error, the frames again."""
    model = FieldModel("polynomial", 3, 1e-5, lo, hi)
    x, _c, _r = _fit_frames(prob, model, w, np.zeros(12))
    chosen, table = choose_model(prob.p_m, prob.targets(x), w, lo, hi, rotation_scale=ROT_SCALE)
    x, _c, r = _fit_frames(prob, chosen, w, x)
    return x, chosen, r, table


def _problem_from_holds(hps: list[HoldPose], poses: dict[str, Any]) -> tuple[_Problem, list[int]]:
    use = [hp for hp in hps if hp.usable]
    T_BE = np.array([poses["poses"][hp.pose]["T_base_flange"] for hp in use], dtype=float)
    p_m = np.array([hp.position for hp in use])
    R_m = frames.quat_to_matrix(np.array([hp.quaternion for hp in use]))
    T_fs0 = np.asarray(poses["T_flange_sensor_nominal"], float)
    b = (T_BE @ T_fs0)[:, :3, 3]
    T_bs0 = _kabsch(p_m, b)
    return _Problem(T_BE, p_m, R_m, T_bs0, T_fs0), [hp.pose for hp in use]


def _check_schedule(poses: dict[str, Any], cell: Any, path: Any) -> None:
    fp = poses.get("cell", {}).get("fingerprint")
    if fp is not None and fp != cell_fingerprint(cell):
        raise InputError(
            f"poses.json was planned for cell {poses['cell'].get('name')!r} (fingerprint {fp}), not this cell "
            f"({cell.name!r}, {cell_fingerprint(cell)}): plan the calibration in this cell", path=path
        )  # fmt: skip


def _issues(hps: list[HoldPose], holds: list[Any], extra: list[int]) -> list[str]:
    """One line per problem pose, one for the outlier samples removed, one per extra stop."""
    issues = [f"pose {hp.pose}: {m}" for hp in hps for m in hp.problems]
    n_out = [int(m.split()[0]) for hp in hps for m in hp.notes if m.endswith("outlier samples removed")]
    if n_out:
        total = sum(hp.samples for hp in hps) + sum(n_out)
        issues.append(f"{sum(n_out)} outlier samples ({100 * sum(n_out) / max(total, 1):.1f} %) removed in "
                      f"{len(n_out)} holds")  # fmt: skip
    issues += [f"stop at {holds[k].t_start:.1f}-{holds[k].t_end:.1f} s matches no planned pose: extra stop, ignored"
               for k in extra]  # fmt: skip
    return issues


def solve_tracker_field(
    demo: Any,
    poses: dict[str, Any],
    cell: Any,
    *,
    poses_path: Any = None,
    recording_path: Any = None,
    holdout_every: int = 5,
    max_residual: float = 0.003,
) -> FieldCalibration:
    """A calibration recording + its poses.json -> :class:`FieldCalibration`.

    Parameters
    ----------
    demo : hp6glue.capture.Demonstration
        The sensor's recording (source frame).
    poses : dict
        ``poses.json`` as written by :func:`hp6glue.calibrate.tracker_plan.plan_tracker_calibration`.
    cell : hp6glue.cell.Cell
    holdout_every : int
        Every n-th usable pose is held out for the before/after report.
    max_residual : float
        A pose whose residual after the fit exceeds this (m, position + lever-weighted orientation) is left
        out and named; more than 20 % such poses refuse the recording.

    Raises
    ------
    InputError
        One clear line: poses from another cell, too few poses found (missed, flagged, out of range), or a
        recording that does not fit the poses (another cell, another poses.json).
    """
    from ..capture.model import FLAG_DEVICE_ERROR, FLAG_OUT_OF_MAP

    _check_schedule(poses, cell, poses_path)
    hold_s = np.array([p["hold_s"] for p in poses["poses"]], float)
    T_plan = np.array([p["T_base_flange"] for p in poses["poses"]], float) @ np.asarray(
        poses["T_flange_sensor_nominal"], float
    )
    good = (np.asarray(demo.flags) & (FLAG_DEVICE_ERROR | FLAG_OUT_OF_MAP)) == 0
    good &= np.isfinite(demo.position).all(axis=1)
    holds = find_holds(demo.t, demo.position, good)
    found = hold_means(demo.t, demo.position, demo.quaternion, good, holds)
    match, extra = match_holds(found, hold_s, T_plan[:, :3, 3], T_plan[:, :3, :3])
    hps = hold_poses(found, match, hold_s, t=demo.t, good=good)
    issues = _issues(hps, holds, extra)
    n_use, M = sum(hp.usable for hp in hps), len(hps)
    if n_use < max(MIN_POSES, 0.6 * M):
        flagged = sum(any("flagged" in m for m in hp.problems) for hp in hps)
        frac = 1.0 - float(good.mean())
        why = (f"the sensor was out of the tracker's range (device flags on {100 * frac:.0f} % of the samples, "
               f"{flagged} poses)" if flagged > 0.2 * M or frac > 0.2
               else f"{len(holds)} stops found for {M} planned poses")  # fmt: skip
        raise InputError(f"only {n_use} of {M} planned poses are usable: {why}; is this the calibration run "
                         "of these poses?", path=recording_path)  # fmt: skip
    prob, pose_ids = _problem_from_holds(hps, poses)
    pad = 0.01
    lo, hi = prob.p_m.min(0) - pad, prob.p_m.max(0) + pad
    w = np.ones(len(pose_ids))
    x, model, r, table = _solve_all(prob, w, lo, hi)
    bad = np.linalg.norm(_scaled(r), axis=1) * SIGMA_P > max_residual
    if bad.mean() > 0.2:
        rms = np.sqrt(np.mean(np.sum(r[:, :3] ** 2, 1))) * 1e3
        raise InputError(f"the recording does not fit the planned poses ({rms:.1f} mm RMS after the fit, "
                         f"{int(bad.sum())} of {len(bad)} poses off): a recording from another cell or of "
                         "another poses.json?", path=recording_path)  # fmt: skip
    if bad.any():
        issues += [f"pose {pose_ids[i]}: residual {np.linalg.norm(r[i, :3]) * 1e3:.1f} mm after the fit: left "
                   "out as an outlier" for i in np.flatnonzero(bad)]  # fmt: skip
        w[bad] = 0.0
        x, model, r, table = _solve_all(prob, w, lo, hi)
    report = _held_out_report(prob, w, lo, hi, model, holdout_every, pose_ids)
    T_bs, T_fs = prob.frames_of(x)
    sig_t, sig_r, cov = _uncertainty(prob, model, w, x, report)
    report.update(poses_planned=M, poses_used=int((w > 0).sum()), issues=issues, model_selection=table,
                  chosen_model={"kind": model.kind, "size": model.size, "regularisation": model.regularisation},
                  fit_rms=_axis_rms(r[w > 0]))  # fmt: skip
    return FieldCalibration(T_bs, T_fs, model, sig_t, sig_r,
                            {"name": cell.name, "fingerprint": cell_fingerprint(cell)}, report, cov)  # fmt: skip


def _held_out_report(
    prob: _Problem, w: Array, lo: Array, hi: Array, model: FieldModel, every: int, pose_ids: list[int]
) -> dict[str, Any]:
    """Fit on all but every ``every``-th usable pose, report the held-out ones before and after."""
    test = np.zeros(len(w), bool)
    test[np.flatnonzero(w > 0)[::every]] = True
    wt = w * ~test
    m = FieldModel(model.kind, model.size, model.regularisation, lo, hi)
    x, _c, _r = _fit_frames(prob, m, wt, np.zeros(12))
    Y = prob.targets(x)[test]
    after = m.basis(prob.p_m[test]) @ m.coef - Y
    before = -Y
    k = int(np.argmax(np.linalg.norm(after[:, :3], axis=1)))
    kr = int(np.argmax(np.linalg.norm(after[:, 3:], axis=1)))
    ids = np.asarray(pose_ids)[test]
    order = np.argsort(np.linalg.norm(prob.p_m[test], axis=1))
    table = {
        "pose": ids[order].tolist(),
        "distance_m": np.linalg.norm(prob.p_m[test], axis=1)[order].tolist(),
        "before_mm": (np.linalg.norm(before[order, :3], axis=1) * 1e3).tolist(),
        "after_mm": (np.linalg.norm(after[order, :3], axis=1) * 1e3).tolist(),
        "before_deg": np.degrees(np.linalg.norm(before[order, 3:], axis=1)).tolist(),
        "after_deg": np.degrees(np.linalg.norm(after[order, 3:], axis=1)).tolist(),
    }
    return {
        "held_out_table": table,
        "held_out_poses": int(test.sum()),
        "held_out_before": _axis_rms(before),
        "held_out_after": _axis_rms(after),
        "worst_position": {"pose": int(ids[k]), "sensor_in_source_m": prob.p_m[test][k].tolist(),
                           "error_mm": float(np.linalg.norm(after[k, :3]) * 1e3)},
        "worst_rotation": {"pose": int(ids[kr]), "sensor_in_source_m": prob.p_m[test][kr].tolist(),
                           "error_deg": float(np.degrees(np.linalg.norm(after[kr, 3:])))},
    }  # fmt: skip


def _uncertainty(
    prob: _Problem, model: FieldModel, w: Array, x: Array, report: dict
) -> tuple[float, float, Array]:
    """1-sigma of T_base_source (largest covariance axis of translation and rotation) and its covariance (6, 6)
    (base-frame rotation vector, translation), from the Gauss-Newton covariance scaled by the held-out
    residual (which includes the field model's misfit)."""
    B = model.raw_basis(prob.p_m)
    Bc = B - model.column_mean
    sw = np.sqrt(w)[:, None]
    Q = Bc @ fit_coefficients(model, Bc, np.eye(len(w)), w) - np.eye(len(w))

    def resid(xx: Array) -> Array:
        return (_scaled(Q @ prob.targets(xx)) * sw).ravel()

    eps = 1e-6
    r0 = resid(x)
    J = np.stack([(resid(x + eps * np.eye(12)[i]) - r0) / eps for i in range(12)], axis=1)
    s = report["held_out_after"]["position_rms_mm"] * 1e-3 / SIGMA_P / np.sqrt(3)
    try:
        cov = np.linalg.inv(J.T @ J) * max(s, 1.0) ** 2
    except np.linalg.LinAlgError:
        return float("inf"), float("inf"), np.diag([np.inf] * 6)
    sig_r = float(np.sqrt(np.linalg.eigvalsh(cov[:3, :3]).max()))
    sig_t = float(np.sqrt(np.linalg.eigvalsh(cov[3:6, 3:6]).max()))
    return sig_t, sig_r, cov[:6, :6]
