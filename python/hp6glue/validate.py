"""``validate``: check an existing INFORM job (ours or anyone's) against a cell, and give a verdict.

job file -> :func:`hp6glue.inform.parse_job` -> :func:`job_fit_checks` (controller rules, control groups,
instructions) -> :func:`place_job_positions` (each robot position in the cell: RECTAN by IK with its RCONF,
PULSE through the cell's pulse data) -> :func:`motion_checks` (reach, joint limits, singularity, joint speed,
collision) -> :class:`~hp6glue.report.ReportData`.

The verdict (:func:`hp6glue.checks.verdict`) is SAFE only when every position the job uses was placed,
solved and checked; a position the cell cannot place (a PULSE job without pulse data, another robot, a tool
or user frame the cell does not define, a position variable set at run time) makes the checks it needs
"not run", with the reason, and the job NOT VALIDATED. A failed check makes it UNSAFE.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .checks import Check
from .plan import checks as per_configuration
from .plan.checks import margin_check

if TYPE_CHECKING:
    from .cell import Cell
    from .inform import Job
    from .outputs import Outcome
    from .pipeline import Progress
    from .robot import Robot

__all__ = [
    "MOTION_CHECKS",
    "PlacedPositions",
    "job_fit_checks",
    "motion_checks",
    "place_job_positions",
    "robot_coordinates",
    "validate_job",
]

#: The checks every robot position must pass before a job is SAFE.
MOTION_CHECKS: tuple[str, ...] = ("reach", "joint_limits", "singularity", "joint_speed", "collision")
_LINEAR = ("MOVL", "MOVC", "MOVS", "SMOVL", "SMOVC", "SMOVS", "IMOV")


# ---------------------------------------------------------------------------------------------- fit
def _rule_check(rule: str, violations: list[Any], what: str) -> Check:
    if not violations:
        return Check.result(f"rule {rule}", True, detail=what)
    first = "; ".join(v.message for v in violations[:3])
    more = f" (+{len(violations) - 3} more)" if len(violations) > 3 else ""
    return Check.result(
        f"rule {rule}", False, margin=-float(len(violations)), unit="violations", detail=f"{first}{more}"
    )


def job_fit_checks(job: Job, cell: Cell) -> list[Check]:
    """Does a parsed job fit this cell's controller? Its INFORM rules (:mod:`hp6glue.inform.rules`, with the
    cell's V= unit and limits), its control groups and whether hp6glue models every instruction."""
    from .inform import rules as inform_rules
    from .inform.model import Verbatim
    from .inform.profiles import resolve_options

    ctl = cell.controller
    profile, opts = resolve_options(
        ctl.type,
        {
            "v_unit": ctl.speed_unit,
            "max_points": ctl.max_points_per_job,
            "linear_speed_range_mm_s": (ctl.v_min * 1e3, ctl.v_max * 1e3),
        },
    )
    by_rule: dict[str, list[Any]] = {}
    for v in inform_rules.check_job(job, profile, opts):
        by_rule.setdefault(v.name, []).append(v)
    # The rules that decide whether this controller accepts the job; the others are listed when broken.
    shown = ["name-length", "name-chars", "tool-range", "user-range", "rconf-length", "speed-v", "speed-vj",
             "references", "max-points"]  # fmt: skip
    checks = [
        _rule_check(r, by_rule.get(r, []), inform_rules.RULES.get(r, r))
        for r in dict.fromkeys(shown + sorted(by_rule))
    ]

    groups = [g for group in job.groups for g in group]
    foreign = [g for g in groups if g != "RB1"]
    if foreign or not groups:
        checks.append(
            Check.skipped(
                "control groups",
                f"the job moves {', '.join(groups) or 'no named control group'}; this cell has one robot "
                "(RB1, the HP6) and no base axis or station, so their motion cannot be checked",
                where="///GROUP",
            )
        )
    else:
        checks.append(Check.result("control groups", True, detail="the job moves RB1 only, the cell's HP6"))
    verbatim = [ins.text for ins in job.instructions if isinstance(ins, Verbatim)]  # op "verbatim"
    if verbatim:
        kinds = sorted({t.split()[0] for t in verbatim if t.split()})
        checks.append(
            Check.skipped(
                "instructions understood",
                f"{len(verbatim)} instruction(s) hp6glue does not model ({', '.join(kinds[:6])}): what they do "
                "in this cell cannot be checked; review them on the pendant",
            )
        )
    else:
        checks.append(
            Check.result("instructions understood", True, detail="every instruction is one hp6glue models")
        )
    return checks


# ---------------------------------------------------------------------------------------------- placing
@dataclass
class PlacedPositions:
    """The job's robot positions placed in the cell, in file order.

    Attributes
    ----------
    labels : list of str
        Position labels (``C00012``) of the placed positions, K of them.
    keys : list of (str, int)
        Their (table, number), in the same order.
    q : ndarray (K, 6), rad
        Joint angles (NaN where IK found no solution with the position's RCONF).
    found : ndarray (K,) bool
        Solved: a joint solution exists (always True for PULSE positions with pulse data).
    T_base_tcp : ndarray (K, 4, 4)
        TCP poses in the robot base (m), from the file (RECTAN) or by FK (PULSE).
    unplaced : dict
        Label -> why the cell cannot place it (positions and run-time variables the job moves to).
    """

    labels: list[str] = field(default_factory=list)
    keys: list[tuple[str, int]] = field(default_factory=list)
    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    found: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    T_base_tcp: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    unplaced: dict[str, str] = field(default_factory=dict)

    def row(self, ref: Any) -> int | None:
        """Index of the placed and solved position a reference (PosRef) names, None otherwise."""
        try:
            k = self.keys.index((ref.kind, ref.index))
        except ValueError:
            return None
        return k if self.found[k] else None


def _why_not_placed(p: Any, cell: Any, pulses: Any, robot_groups: bool, any_tool: bool) -> str | None:
    if not robot_groups:
        return "the job's robot positions are for another robot (no RB1 control group)"
    if p.tool is not None and p.tool != cell.tool.number and not any_tool:
        return f"it uses TOOL {p.tool}, which this cell does not define (its glue gun is TOOL {cell.tool.number})"
    if p.postype == "PULSE":
        if pulses is None:
            return (
                "a PULSE position and the cell has no pulse data ([controller] pulses_per_deg and zero_pulses, "
                "or pulse_parameters = the controller's ALL.PRM; see `hp6glue calibrate pulses`)"
            )
        return None
    if p.postype == "USER" and p.user != cell.workpiece.user_frame:
        return f"it is in USER frame {p.user}, which this cell does not define (it defines USER {cell.workpiece.user_frame})"
    if p.postype in ("TOOL", "MTOOL"):
        return f"POSTYPE {p.postype} positions are relative to where the tool is at run time"
    if p.postype == "ANGLE" or len(p.values) < 6:
        return f"POSTYPE {p.postype} with {len(p.values)} values is not a robot pose"
    return None


def place_job_positions(job: Job, cell: Cell, robot: Robot, any_tool: bool = False) -> PlacedPositions:
    """Every robot position of the job (C and P tables, and the position variables it moves to) in the cell:
    RECTAN in ROBOT/BASE coordinates (the controller's ROBOT frame, URDF link ``base``) or in the cell's user
    frame, solved by IK with its RCONF; PULSE through the cell's pulse data, posed by FK.

    ``any_tool`` places positions taught with another tool as if with the cell's (for showing a job in
    the 3D view; never for checking it)."""
    from .inform import rectan_to_poses

    pulses = cell.controller.pulses()
    robot_groups = any("RB1" in g for g in job.groups)
    out = PlacedPositions()
    rows = [p for p in job.positions if p.kind in ("C", "P")]
    tables = {(p.kind, p.index) for p in job.positions}
    for ref in job.references():
        if ref.kind in ("P", "LP") and (ref.kind, ref.index) not in tables:
            out.unplaced[str(ref)] = "a position variable set at run time (its value is not in the job)"
    placeable = []
    for p in rows:
        why = _why_not_placed(p, cell, pulses, robot_groups, any_tool)
        if why is None:
            placeable.append(p)
        else:
            out.unplaced[p.table_label()] = why
    if not placeable:
        return out
    n = len(placeable)
    q = np.full((n, 6), np.nan)
    T = np.zeros((n, 4, 4))
    pulse = np.array([p.postype == "PULSE" for p in placeable])
    if pulse.any():
        q[pulse] = pulses.to_joints(np.array([p.values[:6] for p in placeable if p.postype == "PULSE"]))
        T[pulse] = robot.fk(q[pulse]) @ cell.tool.T_flange_tcp
    rect = ~pulse
    if rect.any():
        rp = [p for p in placeable if p.postype != "PULSE"]
        Tr = rectan_to_poses([p.values[:6] for p in rp])
        user = np.array([p.postype == "USER" for p in rp])
        Tr[user] = cell.T_base_work @ Tr[user]
        Tr[~user] = cell.robot.T_base_robot_frame @ Tr[~user]  # ROBOT/BASE: the controller's ROBOT frame
        flags = np.array([(list(p.rconf or ()) + [0] * 6)[:6] for p in rp], dtype=np.int64)
        q[rect], _found = robot.ik_rconf(Tr, flags, tool=cell.tool.T_flange_tcp)
        T[rect] = Tr
    out.labels = [p.table_label() for p in placeable]
    out.keys = [(p.kind, p.index) for p in placeable]
    out.q, out.T_base_tcp = q, T
    out.found = np.isfinite(q).all(axis=1)
    return out


def robot_coordinates(cell: Cell, T_base_tcp: np.ndarray) -> np.ndarray:
    """TCP poses in the robot base (m) -> RECTAN values in the controller's ROBOT coordinates (mm, deg),
    what the pendant shows for the current position in ROBOT coordinates. Shape (N, 6)."""
    from .inform import poses_to_rectan

    return poses_to_rectan(np.linalg.inv(cell.robot.T_base_robot_frame) @ np.asarray(T_base_tcp))


# ---------------------------------------------------------------------------------------------- motion
def _not_placed_reason(placed: PlacedPositions) -> str:
    """One sentence: how many positions could not be placed and why (grouped by reason)."""
    by_reason: dict[str, list[str]] = {}
    for label, why in placed.unplaced.items():
        by_reason.setdefault(why, []).append(label)
    parts = []
    for why, labels in by_reason.items():
        shown = ", ".join(labels[:3]) + (f" and {len(labels) - 3} more" if len(labels) > 3 else "")
        parts.append(f"{shown}: {why}")
    return f"{len(placed.unplaced)} position(s) could not be placed in this cell ({'; '.join(parts)})"


def motion_checks(job: Job, cell: Cell, robot: Robot, placed: PlacedPositions) -> list[Check]:
    """Reach, joint limits, singularity, joint speed and collision of the placed positions, and whether
    every position was placed. A check with no position to run on is "not run", with the reason."""
    checks: list[Check] = []
    if placed.unplaced:
        checks.append(Check.skipped("every position checked", _not_placed_reason(placed)))
    elif placed.labels:
        checks.append(
            Check.result(
                "every position checked",
                True,
                detail=f"all {len(placed.labels)} robot positions placed in the cell",
            )
        )
    if not placed.labels:
        reason = (
            "no robot position of the job could be placed in this cell (see 'every position checked')"
            if placed.unplaced
            else "the job has no robot position"
        )
        return checks + [Check.skipped(name, reason) for name in MOTION_CHECKS]
    found, labels = placed.found, placed.labels
    n_bad = int((~found).sum())
    checks.append(
        Check.result(
            "reach", n_bad == 0, margin=-float(n_bad) if n_bad else None, unit="positions",
            detail=f"{len(labels) - n_bad}/{len(labels)} positions reachable with their RCONF by the cell's robot and tool",
            where=labels[int(np.flatnonzero(~found)[0])] if n_bad else "",
        )
    )  # fmt: skip
    if not found.any():
        reason = "no position could be solved (see reach)"
        return checks + [Check.skipped(n, reason) for n in MOTION_CHECKS[1:]]
    qf = placed.q[found]
    lab = [lb for lb, ok in zip(labels, found, strict=True) if ok]
    lim = robot.limits
    dist, joint = per_configuration.joint_limit_distance(
        qf, lim.lower, lim.upper, cell.limits.joint_limit_margin
    )  # (K,) rad
    k = int(np.argmin(dist))
    margin_deg = math.degrees(cell.limits.joint_limit_margin)
    checks.append(
        margin_check("joint_limits", math.degrees(float(dist[k])), "deg", lab[k],
                     f"joint {robot.joint_names[int(joint[k])]} (beyond the {margin_deg:.0f} deg margin)")
    )  # fmt: skip
    sing = per_configuration.wrist_singularity_distance(qf[:, 4], cell.limits.singularity_margin)
    k = int(np.argmin(sing))
    checks.append(
        margin_check("singularity", math.degrees(float(sing[k])), "deg", lab[k], f"|B| = {math.degrees(abs(qf[k, 4])):.1f} deg")
    )  # fmt: skip
    checks.append(_joint_speed_check(job, cell, robot, placed))
    checks.append(_collision_check(cell, robot, qf, lab))
    return checks


def _joint_speed_check(job: Any, cell: Any, robot: Any, placed: PlacedPositions) -> Check:
    """Joint speeds of the moves between two solved positions, at the job's speeds: MOVJ at VJ % of the
    maximum, linear moves at V= (the cell's V unit) over the TCP distance. A move whose speed the job does
    not state (the controller keeps the one before the job) cannot be checked."""
    from .inform import V_UNITS

    vel = robot.limits.velocity * cell.limits.joint_speed_override
    worst: tuple[float, str, str] | None = None
    unknown: list[str] = []
    prev: int | None = None
    speed: dict[str, float] = {}
    for move in job.moves():
        if move.speed is not None:
            speed[move.speed.kind] = move.speed.value
        k = placed.row(move.targets[0]) if move.targets else None
        if k is not None and prev is not None:
            label = str(move.targets[0])
            dq = np.abs(placed.q[k] - placed.q[prev])
            r: float | None = None
            if move.command in _LINEAR and "V" in speed:
                v = speed["V"] / V_UNITS[cell.controller.speed_unit] * 1e-3  # m/s
                L = float(np.linalg.norm(placed.T_base_tcp[k, :3, 3] - placed.T_base_tcp[prev, :3, 3]))
                r, j = per_configuration.joint_speed_ratio(dq, L / max(v, per_configuration.TINY), vel)
                what = (
                    f"{move.command} at V={speed['V']:g} {cell.controller.speed_unit}: joint "
                    f"{robot.joint_names[j]} at {math.degrees(r * vel[j]):.0f} deg/s"
                )
            elif move.command == "MOVJ" and "VJ" in speed:
                r, what = speed["VJ"] / 100.0, f"MOVJ at VJ={speed['VJ']:g} % of the maximum joint speed"
            else:
                unknown.append(f"{move.command} {label}")
            if r is not None and (worst is None or r > worst[0]):
                worst = (r, label, what)
        prev = k
    if unknown:
        return Check.skipped(
            "joint_speed", f"{', '.join(unknown[:3])}: no speed stated in the job before the move"
        )
    if worst is None:
        return Check.result("joint_speed", True, detail="no move between two solved positions")
    return margin_check(
        "joint_speed", per_configuration.joint_speed_margin_pct(worst[0]), "%", worst[1], worst[2]
    )


def _collision_check(cell: Any, robot: Any, qf: np.ndarray, lab: Sequence[str]) -> Check:
    from .plan import build_scene

    scene, _body, nozzle = build_scene(cell, robot)
    hit = np.asarray(scene.check(qf).collision, bool)  # contact, or a clearance pair under its margin
    near = scene.distance(qf)
    dist_m = np.asarray(near.distance, dtype=float)
    # Each pair has its own requirement: the nozzle over the glass its stand-off, everything else the clearance.
    pairs = [tuple(p) if p else ("?", "?") for p in near.pair]
    lim = cell.limits
    required = np.array(
        [lim.nozzle_standoff if set(p) == {nozzle, "glass"} else lim.clearance for p in pairs]
    )
    margin = np.where(np.isfinite(dist_m), dist_m - required, np.inf)
    k = int(np.argmin(margin)) if len(margin) else 0
    return Check.result(
        "collision", not hit.any(), margin=float(margin[k]) * 1e3, unit="mm", where=lab[k],
        detail=f"{int((~hit).sum())}/{len(hit)} positions clear; tightest pair {pairs[k][0]} - {pairs[k][1]} at "
        f"{dist_m[k] * 1e3:.1f} mm (required {required[k] * 1e3:.0f} mm)",
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------- command
def validate_job(
    job_path: str | os.PathLike[str],
    cell_path: str | os.PathLike[str] | None,
    out_dir: Path | None = None,
    progress: Progress | None = None,
) -> Outcome:
    """Parse an existing job (ours or anyone's), run every check against the cell, and report.

    Returns
    -------
    hp6glue.outputs.Outcome
        ``outcome.report.verdict`` is SAFE, NOT VALIDATED or UNSAFE; ``outcome.ok`` only for SAFE.

    Raises
    ------
    InputError
        The job or cell file is missing, unreadable or malformed (exit code 2).
    """
    from .cell import load_cell
    from .inform import parse_job
    from .outputs import Outcome, require_file, write_outputs
    from .pipeline import Progress
    from .plan import robot_for_cell
    from .report import ReportData
    from .report.compose import now, validation_plots_and_scene

    path = require_file(job_path, "job file")
    if cell_path is not None:
        require_file(cell_path, "cell file")
    progress = progress or Progress(["cell", "job", "checks"], enabled=False)
    with progress.stage("cell"):
        cell = load_cell(cell_path)
    with progress.stage("job"):
        job = parse_job(path, v_unit=cell.controller.speed_unit)
    with progress.stage("checks"):
        checks = job_fit_checks(job, cell)
        robot = robot_for_cell(cell)
        placed = place_job_positions(job, cell, robot)
        checks.extend(motion_checks(job, cell, robot, placed))
        ok = placed.found
        plots, scene = validation_plots_and_scene(
            cell,
            robot,
            placed.q[ok],
            [lb for lb, f in zip(placed.labels, ok, strict=True) if f],
            placed.T_base_tcp[ok],
        )
    notes, facts = _job_notes(job, placed), _job_facts(path, job, cell, placed)
    data = ReportData(f"Validation of {job.name}", checks, facts, notes, plots, scene, now())
    outcome = Outcome(
        data, job=path, facts={"command": "validate", "cell": str(cell.path) if cell.path else None}
    )
    if out_dir is not None:
        write_outputs(outcome, out_dir)
    return outcome


def _job_notes(job: Any, placed: PlacedPositions) -> list[str]:
    """What the validation of this job does not cover."""
    notes = []
    if placed.labels:
        notes.append(
            "positions are checked where they are taught; the motions between them are not interpolated here"
        )
    if any(getattr(i, "op", "") == "jump" for i in job.instructions):
        notes.append(
            "the job jumps: joint speeds are checked between positions in the order they are written"
        )
    return notes


def _job_facts(path: Path, job: Any, cell: Any, placed: PlacedPositions) -> list[tuple[str, str]]:
    """The report's facts of a validation: job, cell, positions, moves, groups, the first position."""
    ok = placed.found
    moves = sum(1 for ins in job.instructions if getattr(ins, "op", "") == "move")
    facts = [
        ("job", f"{path} (//NAME {job.name})"),
        ("cell", str(cell.path or "bundled example cell")),
        ("positions", f"{job.point_count} ({', '.join(f'{k} {n}' for k, n in zip(('C', 'BC', 'EC', 'P', 'BP', 'EX'), job.npos, strict=True) if n)})"),
        ("moves", str(moves)),
        ("groups", " / ".join("+".join(g) for g in job.groups)),
    ]  # fmt: skip
    if ok.any():
        first = robot_coordinates(cell, placed.T_base_tcp[ok][:1])[0]
        label = placed.labels[int(np.flatnonzero(ok)[0])]
        facts.append(
            (
                f"{label} in ROBOT coordinates",
                ", ".join(f"{v:.3f}" for v in first[:3])
                + " mm; "
                + ", ".join(f"{v:.2f}" for v in first[3:])
                + " deg",
            )
        )
    return facts
