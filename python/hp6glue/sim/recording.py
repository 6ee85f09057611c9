"""A simulated demonstration as data: the truth per device frame beside what the tracker reported
(:class:`SimulatedRecording`), written in the real recording formats plus the ground truth
(``<stem>.truth.npz`` + ``.json``), which :func:`load_ground_truth` reads back (:class:`GroundTruth`), and the
bead line the worker followed (:func:`bead_line`), for scoring a program independently of the pipeline.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import frames
from ..capture.writers import TrackerFrames, write_ascii, write_binary, write_corpus_csv, write_fieldtrip_csv
from ..errors import InputError
from ..io import atomic_write
from .field import TrackerField
from .tracker import TrackerModel
from .worker import PHASE_TRAVEL, SkillModel, _rot

#: format name -> file suffix written by :meth:`SimulatedRecording.write`
FORMATS = {"csv": ".csv", "corpus": ".corpus.csv", "bin": ".bin", "ascii": ".txt"}
_WRITERS: dict[str, Callable[..., Any]] = {
    "csv": write_fieldtrip_csv,
    "corpus": write_corpus_csv,
    "bin": write_binary,
    "ascii": write_ascii,
}
_TRUTH_ARRAYS = (
    "t",
    "tip_position",
    "path_position",
    "gun_quaternion",
    "tcp_speed",
    "s",
    "bead_on",
    "phase",
    "travel_angle",
    "work_angle",
    "spin",
    "marker_position",
    "marker_quaternion",
    "mirrored",
)


@dataclass
class SimulatedRecording:
    """A simulated demonstration: the truth per device frame and what the tracker reported.

    Truth arrays have one row per device frame ``k`` (time ``t = k / rate_hz``), before any dropout.
    Reported arrays have one row per frame kept (``reported_frame``), one block per sensor.
    """

    rate_hz: float
    t: NDArray[np.float64]
    tip_position: NDArray[np.float64]  #: (F, 3) m, work frame (with the hand's wander)
    path_position: NDArray[np.float64]  #: (F, 3) m, the nominal path point at arclength s
    gun_quaternion: NDArray[np.float64]  #: (F, 4) R_W_T
    tcp_speed: NDArray[np.float64]  #: (F,) m/s
    s: NDArray[np.float64]  #: (F,) m along the path
    bead_on: NDArray[np.bool_]
    phase: NDArray[np.int64]
    travel_angle: NDArray[np.float64]
    work_angle: NDArray[np.float64]
    spin: NDArray[np.float64]
    marker_position: NDArray[np.float64]  #: (S, F, 3) true, source frame
    marker_quaternion: NDArray[np.float64]  #: (S, F, 4) true, source frame
    reported: TrackerFrames
    mirrored: NDArray[np.bool_]  #: (S, K) reported mirrored by the hemisphere ambiguity
    T_source_work: NDArray[np.float64]
    T_marker_tip: NDArray[np.float64]
    skill: SkillModel
    tracker: TrackerModel
    field: TrackerField | None
    sensors: tuple[int, ...]
    seed: int
    path_length: float
    closed: bool

    @property
    def reported_frame(self) -> NDArray[np.int64]:
        return self.reported.frame

    def write(
        self,
        directory: str | os.PathLike[str],
        formats: Sequence[str] = ("csv", "bin"),
        *,
        stem: str = "demo",
        units: dict[str, str] | None = None,
    ) -> dict[str, Path]:
        """Write the recording in each format and the ground truth.

        Parameters
        ----------
        directory : path-like
        formats : sequence of {"csv", "corpus", "bin", "ascii"}
            ``csv`` is the FieldTrip layout (cm, Euler), ``corpus`` the corpus layout (inches, quaternions,
            bursty host time), ``bin`` LIBERTY binary (inches, ``O*,8,9,2,7,1``), ``ascii`` LIBERTY ASCII
            (inches, ``O*,3,7,9,1``).
        stem : str
            File name stem.
        units : dict, optional
            Position unit per format, e.g. ``{"csv": "mm"}``.

        Returns
        -------
        dict
            format -> path, plus ``truth_npz`` and ``truth_json``.
        """
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        units = {"csv": "cm", "corpus": "in", "bin": "in", "ascii": "in", **(units or {})}
        out: dict[str, Path] = {}
        for fmt in formats:
            if fmt not in FORMATS:
                raise ValueError(f"unknown format {fmt!r}; choose from {sorted(FORMATS)}")
            p = d / f"{stem}{FORMATS[fmt]}"
            _WRITERS[fmt](p, self.reported, units=units[fmt])
            out[fmt] = p
        npz = d / f"{stem}.truth.npz"
        js = d / f"{stem}.truth.json"
        with atomic_write(npz, "wb") as f:
            np.savez_compressed(f, **self._truth_arrays())
        with atomic_write(js, "w", encoding="utf-8") as f:
            json.dump(self._truth_meta(out, npz.name), f, indent=2)
        out["truth_npz"], out["truth_json"] = npz, js
        return out

    def _truth_arrays(self) -> dict[str, Any]:
        """The arrays of ``<stem>.truth.npz``: the truth per device frame and the reported frames."""
        arrays: dict[str, Any] = {k: getattr(self, k) for k in _TRUTH_ARRAYS}
        arrays.update(
            reported_frame=self.reported.frame,
            reported_position=self.reported.position,
            reported_quaternion=self.reported.quaternion,
            reported_error_code=self.reported.error_code,
            reported_repeat=self.reported.repeat,
            T_source_work=self.T_source_work,
            T_marker_tip=self.T_marker_tip,
        )
        return arrays

    def _truth_meta(self, files: dict[str, Path], npz_name: str) -> dict[str, Any]:
        """The contents of ``<stem>.truth.json``: the models, the dirt, the files written."""
        tracker = {
            k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self.tracker).items()
        }
        tracker["out_of_map_distance"] = (
            None if not np.isfinite(self.tracker.out_of_map_distance) else self.tracker.out_of_map_distance
        )
        return {
            "what": "hp6glue simulated demonstration ground truth (SI units: m, rad, s; quaternions w, x, y, z)",
            "rate_hz": self.rate_hz,
            "sensors": list(self.sensors),
            "seed": self.seed,
            "closed": self.closed,
            "path_length_m": self.path_length,
            "T_source_work": self.T_source_work.tolist(),
            "T_marker_tip": self.T_marker_tip.tolist(),
            "skill": dataclasses.asdict(self.skill),
            "tracker": tracker,
            "field": None if self.field is None else self.field.to_dict(),
            "dirt": {
                "dropped_frames": int(self.t.size - self.reported.frame.size),
                "repeated_frames": int(self.reported.repeat.sum()),
                "mirrored_samples": int(self.mirrored.sum()),
                "out_of_map_samples": int((self.reported.error_code != 0).sum()),
            },
            "files": {k: v.name for k, v in files.items()},
            "truth_npz": npz_name,
        }


@dataclass
class GroundTruth:
    """The ground truth written next to a simulated recording (see :meth:`SimulatedRecording.write`)."""

    meta: dict[str, Any]
    arrays: dict[str, NDArray[Any]] = field(repr=False)

    def __getattr__(self, name: str) -> Any:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)

    @property
    def T_source_work(self) -> NDArray[np.float64]:
        return self.arrays["T_source_work"]

    @property
    def T_marker_tip(self) -> NDArray[np.float64]:
        return self.arrays["T_marker_tip"]

    @property
    def rate_hz(self) -> float:
        return float(self.meta["rate_hz"])


def bead_line(truth: SimulatedRecording | GroundTruth) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The bead line the simulated worker followed, while moving along it: points (M, 3) on the glass and
    unit surface normals (M, 3), work frame, m.

    The normals come back from the true gun orientation and angles: ``R_W_P = R_W_T (Ry(travel) Rx(work)
    Rz(spin))^T`` and ``n = -z`` of P (the module's convention). Scoring a program's TCP path against this line
    (raised by the stand-off) is independent of the pipeline's own reading of the CAD.
    """
    m = np.asarray(truth.phase) == PHASE_TRAVEL
    R_WT = frames.quat_to_matrix(np.asarray(truth.gun_quaternion)[m])
    a = {k: np.asarray(getattr(truth, k))[m] for k in ("travel_angle", "work_angle", "spin")}
    R_PT = _rot("y", a["travel_angle"]) @ _rot("x", a["work_angle"]) @ _rot("z", a["spin"])
    n = -(R_WT @ np.swapaxes(R_PT, 1, 2))[:, :, 2]
    return np.asarray(truth.path_position, dtype=np.float64)[m], n


def load_ground_truth(path: str | os.PathLike[str]) -> GroundTruth:
    """Load ``<stem>.truth.json`` (or its directory when it holds exactly one) and its ``.npz``."""
    p = Path(path)
    if p.is_dir():
        cands = sorted(p.glob("*.truth.json"))
        if len(cands) != 1:
            raise InputError(f"expected one *.truth.json in the folder, found {len(cands)}", path=p)
        p = cands[0]
    elif p.suffix == ".npz":
        p = p.with_suffix(".json")
    try:
        meta = json.loads(p.read_text(encoding="utf-8"))
        with np.load(p.parent / meta["truth_npz"]) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, KeyError, ValueError) as exc:
        raise InputError(f"not a simulator ground truth: {exc}", path=p) from None
    return GroundTruth(meta=meta, arrays=arrays)
