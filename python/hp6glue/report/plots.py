"""The report's standard plots, built from plain arrays (SI units in, display units chosen here).

Each builder returns a :class:`Plot`; pass ``None`` for a series that does not exist and the plot says
what is missing rather than failing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .model import Curve, Limit, Plot, SceneMesh

DEG = 180.0 / np.pi
STYLE_BY_SOURCE = {"demonstration (raw)": "thin", "smoothed": "dashed", "program": "solid"}


def angle_plots(series: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray] | None]) -> list[Plot]:
    """Work and travel angles along the bead.

    Parameters
    ----------
    series : mapping label -> (s (N,) m, work (N,) rad, travel (N,) rad) or None
        Typically ``"demonstration (raw)"``, ``"smoothed"`` and ``"program"``.
    """
    present = {k: v for k, v in series.items() if v is not None}
    plots = []
    for title, idx in (("Work angle along the bead", 1), ("Travel (push) angle along the bead", 2)):
        curves = [
            Curve(label, v[0], v[idx], STYLE_BY_SOURCE.get(label, "solid")) for label, v in present.items()
        ]
        plots.append(
            Plot(
                title,
                "arclength s [mm]",
                "angle [deg]",
                curves,
                x_scale=1000.0,
                y_scale=DEG,
                missing="" if curves else "no demonstration or program angles",
                caption="Demonstration raw (thin), zero-phase smoothed (dashed), as programmed (solid).",
            )
        )
    return plots


def _along_path_mm(title: str, y_label: str, curves: list[Curve], limits: list[Limit], missing: str) -> Plot:
    """A plot against arclength of values in m, both axes shown in mm (``missing`` when no curve)."""
    return Plot(title, "arclength s [mm]", y_label, curves, limits, x_scale=1000.0, y_scale=1000.0,
                missing="" if curves else missing)  # fmt: skip


def speed_plot(
    series: Mapping[str, tuple[np.ndarray, np.ndarray] | None], v_max: float | None = None
) -> Plot:
    """TCP speed along the bead: label -> (s (N,) m, speed (N,) m/s)."""
    curves = [
        Curve(k, v[0], v[1], STYLE_BY_SOURCE.get(k, "solid")) for k, v in series.items() if v is not None
    ]
    limits = [Limit("max TCP speed", v_max)] if v_max else []
    return _along_path_mm("TCP speed along the bead", "speed [mm/s]", curves, limits, "no speed profile")


def joint_plots(
    t: np.ndarray | None,
    q: np.ndarray | None,
    lower: Sequence[float] | None,
    upper: Sequence[float] | None,
    names: Sequence[str] = ("S", "L", "U", "R", "B", "T"),
    x_label: str = "time [s]",
) -> list[Plot]:
    """One plot per joint: angle against its limits. ``q`` (K, J) rad, ``t`` (K,)."""
    if q is None or t is None or len(q) == 0:
        return [Plot("Joint trajectories", x_label, "angle [deg]", missing="no joint solutions")]
    q = np.asarray(q, dtype=float)
    plots = []
    for j in range(q.shape[1]):
        name = names[j] if j < len(names) else f"J{j + 1}"
        limits = []
        if lower is not None:
            limits.append(Limit(f"{name} min", float(lower[j]), "lower"))
        if upper is not None:
            limits.append(Limit(f"{name} max", float(upper[j]), "upper"))
        plots.append(
            Plot(f"Joint {name}", x_label, "angle [deg]", [Curve(name, t, q[:, j])], limits, y_scale=DEG)
        )
    return plots


def clearance_plot(s: np.ndarray | None, clearance: np.ndarray | None, margin: float | None) -> Plot:
    """Smallest distance robot+tool to the cell along the path (m), with the required margin (m)."""
    curves = [Curve("clearance", s, clearance)] if s is not None and clearance is not None else []
    limits = [Limit("required margin", margin, "lower")] if margin is not None else []
    return _along_path_mm(
        "Clearance along the path", "clearance [mm]", curves, limits, "no collision model for this cell"
    )


def singularity_plot(
    x: np.ndarray | None,
    value: np.ndarray | None,
    threshold: float | None,
    y_label: str = "manipulability",
    x_label: str = "arclength s [mm]",
    x_scale: float = 1000.0,
) -> Plot:
    """A singularity measure along the path (larger is farther from singular), with its threshold."""
    curves = [Curve("singularity margin", x, value)] if x is not None and value is not None else []
    limits = [Limit("threshold", threshold, "lower")] if threshold is not None else []
    return Plot(
        "Singularity margin along the path",
        x_label,
        y_label,
        curves,
        limits,
        x_scale=x_scale,
        missing="" if curves else "no joint solutions",
    )


def box_mesh(
    name: str, size: Sequence[float], T_world_box: np.ndarray, color: str, opacity: float = 1.0
) -> SceneMesh:
    """An axis-aligned box of ``size`` (3,) m centred on its frame, as a SceneMesh."""
    hx, hy, hz = (0.5 * float(v) for v in size)
    v = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    f = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    return SceneMesh(name, v, f, color, opacity, T_world_box)
