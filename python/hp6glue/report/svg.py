"""Inline SVG line plots for the report, drawn by our own code (no plotting library, no network).

A plot is a few hundred points per curve at most: long series are decimated by keeping each bucket's
minimum and maximum, so peaks (speed spikes, clearance minima) survive.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from html import escape

import numpy as np

from .model import Plot

WIDTH, HEIGHT = 600, 250
MARGIN_L, MARGIN_R, MARGIN_T, MARGIN_B = 62, 16, 28, 40
MAX_POINTS = 800
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#17becf", "#7f7f7f")
DASH = {"solid": "", "dashed": "6 4", "dotted": "2 3", "thin": ""}


def nice_ticks(lo: float, hi: float, count: int = 6) -> np.ndarray:
    """Round tick values covering [lo, hi] with about ``count`` ticks (steps of 1, 2 or 5 x 10^k)."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return np.array([0.0])
    if hi <= lo:
        hi = lo + (abs(lo) * 0.1 or 1.0)
    raw = (hi - lo) / max(count - 1, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw)
    start = math.ceil(lo / step - 1e-9) * step
    ticks = np.arange(start, hi + step * 1e-6, step)
    return np.round(ticks / step) * step


def decimate(x: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """At most ``max_points`` points: per bucket the min and max of y (in x order), NaNs kept as gaps."""
    n = len(x)
    if n <= max_points:
        return x, y
    buckets = max_points // 2
    edges = np.linspace(0, n, buckets + 1).astype(int)
    keep = []
    for a, b in itertools.pairwise(edges):
        seg = y[a:b]
        if np.all(np.isnan(seg)):
            keep.append(a)
            continue
        i, j = a + int(np.nanargmin(seg)), a + int(np.nanargmax(seg))
        keep.extend(sorted({i, j}))
    idx = np.asarray(keep)
    return x[idx], y[idx]


def _fmt(v: float) -> str:
    if v == 0:
        return "0"
    a = abs(v)
    if 1000 <= a < 1e7:
        return f"{v:.0f}"
    if a >= 1e7 or a < 0.01:
        return f"{v:.3g}"
    return f"{v:.4g}"


@dataclass
class _Axes:
    """The data window of a plot and its pixel box: ``sx`` / ``sy`` map data to SVG coordinates."""

    x0: float
    x1: float
    y0: float
    y1: float
    pw: float
    ph: float

    def sx(self, v):
        return MARGIN_L + (np.asarray(v) - self.x0) / (self.x1 - self.x0) * self.pw

    def sy(self, v):
        return MARGIN_T + (1.0 - (np.asarray(v) - self.y0) / (self.y1 - self.y0)) * self.ph


def _limit_bands(plot: Plot, limit_vals: list[float], ax: _Axes, plot_id: str) -> list[str]:
    """Each limit as a line with its label and a shaded band on its forbidden side."""
    out = []
    for lim, val in zip(plot.limits, limit_vals, strict=True):
        if not np.isfinite(val):
            continue
        yv = float(ax.sy(val))
        top, bottom = (MARGIN_T, yv) if lim.side == "upper" else (yv, MARGIN_T + ax.ph)
        out.append(
            f'<rect x="{MARGIN_L}" y="{min(top, bottom):.1f}" width="{ax.pw}" height="{abs(bottom - top):.1f}" '
            f'class="beyond" clip-path="url(#{plot_id}-clip)"/>'
        )
        out.append(
            f'<line x1="{MARGIN_L}" x2="{MARGIN_L + ax.pw}" y1="{yv:.1f}" y2="{yv:.1f}" class="limit"/>'
            f'<text x="{MARGIN_L + ax.pw - 4}" y="{yv - 3:.1f}" text-anchor="end" class="lt">{escape(lim.label)}</text>'
        )
    return out


def _grid(ax: _Axes, xt, yt) -> list[str]:
    """Grid lines and tick labels of both axes (ticks outside the window are left out)."""
    inside_x = [v for v in xt if ax.x0 - 1e-9 <= v <= ax.x1 + 1e-9]
    inside_y = [v for v in yt if ax.y0 - 1e-9 <= v <= ax.y1 + 1e-9]
    bottom, right = MARGIN_T + ax.ph, MARGIN_L + ax.pw
    out = [
        f'<line x1="{px:.1f}" x2="{px:.1f}" y1="{MARGIN_T}" y2="{bottom}" class="grid"/>'
        f'<text x="{px:.1f}" y="{bottom + 14}" text-anchor="middle">{_fmt(v)}</text>'
        for v, px in zip(inside_x, (float(ax.sx(v)) for v in inside_x), strict=True)
    ]
    out += [
        f'<line x1="{MARGIN_L}" x2="{right}" y1="{py:.1f}" y2="{py:.1f}" class="grid"/>'
        f'<text x="{MARGIN_L - 5}" y="{py + 4:.1f}" text-anchor="end">{_fmt(v)}</text>'
        for v, py in zip(inside_y, (float(ax.sy(v)) for v in inside_y), strict=True)
    ]
    return out


def _polyline_runs(px: np.ndarray, py: np.ndarray) -> list[list[str]]:
    """Point lists of the finite runs: NaN splits the polyline (gaps in the data stay gaps)."""
    finite = np.isfinite(px) & np.isfinite(py)
    runs, cur = [], []
    for a, b, ok in zip(px, py, finite, strict=True):
        if ok:
            cur.append(f"{a:.1f},{b:.1f}")
        elif cur:
            runs.append(cur)
            cur = []
    if cur:
        runs.append(cur)
    return runs


def _curves(plot: Plot, xs, ys, ax: _Axes, plot_id: str) -> tuple[list[str], list[tuple[str, str, str]]]:
    """The curves as polylines, and the legend entries (colour, dash, label)."""
    out, legend = [], []
    for i, (curve, x, y) in enumerate(zip(plot.curves, xs, ys, strict=True)):
        color = PALETTE[i % len(PALETTE)]
        xd, yd = decimate(x, y)
        width = 1.0 if curve.style == "thin" else 1.8
        dash = DASH.get(curve.style, "")
        dash_attr = f' stroke-dasharray="{dash}"' if dash else ""
        opacity = ' stroke-opacity="0.55"' if curve.style == "thin" else ""
        for run in _polyline_runs(ax.sx(xd), ax.sy(yd)):
            out.append(
                f'<polyline points="{" ".join(run)}" fill="none" stroke="{color}" stroke-width="{width}"'
                f'{dash_attr}{opacity} clip-path="url(#{plot_id}-clip)"/>'
            )
        legend.append((color, dash, curve.label))
    return out, legend


def _legend(legend: list[tuple[str, str, str]]) -> list[str]:
    """One row under the title, inside the plot's top-left corner."""
    out = []
    lx: float = MARGIN_L + 8
    for color, dash, label in legend:
        dash_attr = f' stroke-dasharray="{dash}"' if dash else ""
        out.append(
            f'<line x1="{lx}" x2="{lx + 18}" y1="{MARGIN_T + 12}" y2="{MARGIN_T + 12}" stroke="{color}" '
            f'stroke-width="2"{dash_attr}/><text x="{lx + 22}" y="{MARGIN_T + 16}" class="lg">{escape(label)}</text>'
        )
        lx += 30 + 6.5 * len(label)
    return out


def render_plot(plot: Plot, plot_id: str) -> str:
    """The plot as an ``<svg>`` element string (or a note when it has no data)."""
    title = escape(plot.title)
    if plot.missing or not any(len(c.x) for c in plot.curves):
        reason = escape(plot.missing or "no data")
        return (
            f'<div class="plot missing" id="{plot_id}"><h3>{title}</h3><p>Not available: {reason}</p></div>'
        )
    xs = [c.x * plot.x_scale for c in plot.curves]
    ys = [c.y * plot.y_scale for c in plot.curves]
    limit_vals = [lim.value * plot.y_scale for lim in plot.limits]
    all_x = np.concatenate(xs)
    all_y = np.concatenate([*ys, np.asarray(limit_vals, dtype=float)])
    all_x, all_y = all_x[np.isfinite(all_x)], all_y[np.isfinite(all_y)]
    if all_x.size == 0 or all_y.size == 0:
        return f'<div class="plot missing" id="{plot_id}"><h3>{title}</h3><p>Not available: no finite values</p></div>'
    x0, x1 = float(all_x.min()), float(all_x.max())
    y0, y1 = float(all_y.min()), float(all_y.max())
    pad = (y1 - y0) * 0.05 or (abs(y0) * 0.05 or 1.0)
    y0, y1 = y0 - pad, y1 + pad
    if x1 <= x0:
        x1 = x0 + 1.0
    ax = _Axes(x0, x1, y0, y1, WIDTH - MARGIN_L - MARGIN_R, HEIGHT - MARGIN_T - MARGIN_B)
    pw, ph = ax.pw, ax.ph
    out = [
        f'<figure class="plot" id="{plot_id}"><svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {WIDTH} {HEIGHT}" '
        f'width="{WIDTH}" height="{HEIGHT}" role="img" aria-label="{title}">',
        f'<text x="{WIDTH / 2}" y="16" text-anchor="middle" class="pt">{title}</text>',
        f'<clipPath id="{plot_id}-clip"><rect x="{MARGIN_L}" y="{MARGIN_T}" width="{pw}" height="{ph}"/></clipPath>',
        f'<rect x="{MARGIN_L}" y="{MARGIN_T}" width="{pw}" height="{ph}" class="frame"/>',
    ]
    out += _limit_bands(plot, limit_vals, ax, plot_id)
    out += _grid(ax, nice_ticks(x0, x1), nice_ticks(y0, y1))
    out.append(
        f'<text x="{MARGIN_L + pw / 2}" y="{HEIGHT - 6}" text-anchor="middle" class="al">{escape(plot.x_label)}</text>'
        f'<text transform="translate(14 {MARGIN_T + ph / 2}) rotate(-90)" text-anchor="middle" class="al">'
        f"{escape(plot.y_label)}</text>"
    )
    curves, legend = _curves(plot, xs, ys, ax, plot_id)
    out += curves
    out += _legend(legend)
    out.append("</svg>")
    if plot.caption:
        out.append(f"<figcaption>{escape(plot.caption)}</figcaption>")
    out.append("</figure>")
    return "".join(out)
