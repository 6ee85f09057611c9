"""The tracker-error corrections of skill transfer: the estimates of :mod:`.tilt` applied to the
demonstration's samples, bead by bead, and the beads associated again (unchanged when a bead would be lost)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .. import frames
from .association import associate
from .model import Array, BeadAssociation, DensePath
from .paths import _nearest_normals
from .tilt import TiltEstimate, estimate_path_offset, estimate_tilt_error

if TYPE_CHECKING:
    from ..cell import ProcessConfig


def _tilt_from_height(
    t: Array,
    p_work: Array,
    lever: Array,
    assocs: Sequence[BeadAssociation],
    paths: Sequence[DensePath],
    proc: ProcessConfig,
    z_basis: Array | None = None,
) -> list[TiltEstimate | None]:
    """:func:`estimate_tilt_error` on each bead's samples (None for a bead too short or without a lever arm),
    refitted with the noise it finds when that is larger than configured; ``z_basis`` (N, Q): the z-error
    model's terms per sample, fitted as nuisance."""
    out: list[TiltEstimate | None] = []
    for a in assocs:
        i = a.sample_index
        if len(i) < 50 or float(np.median(np.linalg.norm(lever[i], axis=1))) < 0.01:
            out.append(None)
            continue
        dp = paths[a.bead].reversed() if a.reversed else paths[a.bead]
        pts, _, nn = dp.at(a.s)
        height = np.sum((p_work[i] - pts) * nn, axis=1) - proc.demo_standoff
        lever_x_normal = np.cross(lever[i], nn)
        nuisance = None if z_basis is None else z_basis[i]
        spacing, prior = proc.tilt_error_time_scale, proc.tilt_error_prior
        est = estimate_tilt_error(t[i], height, lever_x_normal, spacing=spacing, prior=prior,
                                  noise=proc.demo_height_noise, nuisance=nuisance)  # fmt: skip
        if est.residual_rms > proc.demo_height_noise:
            # the height moves more than configured: weigh the data by what is seen, so the prior holds more
            est = estimate_tilt_error(t[i], height, lever_x_normal, spacing=spacing, prior=prior,
                                      noise=est.residual_rms, nuisance=nuisance)  # fmt: skip
        out.append(est)
    return out


def _remove_tilt_error(
    t: Array,
    p_work: Array,
    R_work: Array,
    sensor_work: Array,
    assocs: list[BeadAssociation],
    paths: Sequence[DensePath],
    proc: ProcessConfig,
    notes: list[str],
    z_basis: Array | None = None,
) -> tuple[Array, Array, list[BeadAssociation]]:
    """Estimate the tilt error per bead (:func:`estimate_tilt_error`), correct the beads where it explains more
    of the tip's height than remains, and associate those beads again. Returns (tip positions, orientations,
    associations) and appends what was done to ``notes``; unchanged when nothing is applied or when a bead
    would be lost."""
    lever = p_work - sensor_work
    ests = _tilt_from_height(t, p_work, lever, assocs, paths, proc, z_basis)
    use = []
    for a, est in zip(assocs, ests, strict=True):
        if est is None:
            continue
        if est.explained_rms > est.residual_rms:
            use.append((a, est))
        else:
            notes.append(
                f"bead {a.bead}: tracker tilt error not removed: the tip's height over the glass varies by "
                f"{est.residual_rms * 1e3:.2f} mm RMS beyond the {est.explained_rms * 1e3:.2f} mm a tilt error "
                f"would explain (the worker's own height changes dominate)"
            )
    if not use:
        return p_work, R_work, assocs
    # each bead and a second either side; a sample between two beads takes the nearer bead's estimate
    lo = np.array([a.t_start - 1.0 for a, _ in use])
    hi = np.array([a.t_end + 1.0 for a, _ in use])
    inside = (t[:, None] >= lo) & (t[:, None] <= hi)
    w = np.flatnonzero(inside.any(axis=1))
    gap = np.maximum(lo[None] - t[w, None], t[w, None] - hi[None])
    which = np.argmin(gap, axis=1)
    e = np.zeros((len(w), 3))
    for k, (_, est) in enumerate(use):
        m = which == k
        e[m] = est.at(t[w][m])
    # correct only the component each sample sees (about r x n): the rest is the prior's guess
    _, nn = _nearest_normals(paths, p_work[w])
    u = np.cross(lever[w], nn)
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
    e = np.sum(e * u, axis=1, keepdims=True) * u
    fix = frames.rotvec_to_matrix(-e)
    p_new, R_new = p_work.copy(), R_work.copy()
    R_new[w] = fix @ R_work[w]
    p_new[w] = sensor_work[w] + np.einsum("nij,nj->ni", fix, lever[w])
    again = {
        a.bead: dataclasses.replace(a, sample_index=w[a.sample_index])
        for a in associate(t[w], p_new[w], paths, min_speed=proc.min_bead_speed)
    }
    if any(a.bead not in again for a, _ in use):
        notes.append("tracker tilt error not removed: a bead was no longer found after the correction")
        return p_work, R_work, assocs
    fixed = {a.bead for a, _ in use}
    out = [again[a.bead] if a.bead in fixed else a for a in assocs]
    for a, est in use:
        on = np.searchsorted(w, again[a.bead].sample_index)
        ed = np.degrees(np.linalg.norm(e[on], axis=1))
        notes.append(
            f"bead {a.bead}: tracker tilt error estimated from the tip's height over the glass and removed: "
            f"{np.sqrt(np.mean(ed**2)):.2f} deg RMS (max {ed.max():.2f}); it explains "
            f"{est.explained_rms * 1e3:.2f} mm RMS of the height, {est.residual_rms * 1e3:.2f} mm remain"
            + (f" (constant offset {est.offset * 1e3:+.1f} mm)" if abs(est.offset) > 5e-4 else "")
        )
    return p_new, R_new, sorted(out, key=lambda a: a.t_start)


def _remove_path_offset(
    t: Array,
    p_work: Array,
    assocs: list[BeadAssociation],
    paths: Sequence[DensePath],
    proc: ProcessConfig,
    notes: list[str],
) -> tuple[Array, list[BeadAssociation]]:
    """:func:`estimate_path_offset` per bead, subtracted from its samples (a second either side too), then the
    beads associated again. Unchanged when a bead would be lost."""
    p_new = p_work.copy()
    done = []
    for a in assocs:
        dp = paths[a.bead].reversed() if a.reversed else paths[a.bead]
        i = a.sample_index
        if len(i) < 50:
            continue
        c, tt, nn = dp.at(a.s)
        side = np.cross(nn, tt)
        lat = np.sum((p_work[i] - c) * side, axis=1)
        off, _ = estimate_path_offset(a.s, lat, side, period=dp.length if dp.closed else None)
        # the samples between bead start and end, and a second either side (held at the ends' offsets)
        w = np.flatnonzero((t >= a.t_start - 1.0) & (t <= a.t_end + 1.0))
        ti = t[i]
        full = np.stack([np.interp(t[w], ti, off[:, k]) for k in range(3)], axis=1)
        p_new[w] = p_work[w] - full
        along = np.sum(off * tt, axis=1)
        done.append((a.bead, float(np.sqrt(np.mean(along**2))), float(np.abs(along).max())))
    if not done:
        return p_work, assocs
    again = {a.bead: a for a in associate(t, p_new, paths, min_speed=proc.min_bead_speed)}
    if any(b not in again for b, _, _ in done):
        notes.append("the tracker's offset along the path was not removed: a bead was no longer found")
        return p_work, assocs
    for b, rms, mx in done:
        notes.append(
            f"bead {b}: the measured tip's offset from the path (the tracker's x/y distortion) estimated from the "
            f"lateral residual and removed: along the path {rms * 1e3:.2f} mm RMS, max {mx * 1e3:.2f} mm"
        )
    fixed = {b for b, _, _ in done}
    out = [again[a.bead] if a.bead in fixed else a for a in assocs]
    return p_new, sorted(out, key=lambda a: a.t_start)
