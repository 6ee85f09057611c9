"""Planning: a :class:`~hp6glue.skill.ToolPath` + the cell -> a validated :class:`RobotProgram`.

What it does (each result recorded as a :class:`Check` with its margin, per waypoint and per segment):

- path IK of every waypoint on one configuration (the kinematics stage's ``Robot.path_ik``), using the free
  spin about the round nozzle's axis within the configured range only when the demonstrated spin is not
  feasible, and reporting what it changed;
- the motions as the controller executes them: MOVL is linear in Cartesian space (position linear, the
  orientation slerped in proportion: :mod:`hp6glue.motion`), so every MOVL segment is densely interpolated
  and solved again, to catch a singularity, a joint limit or a configuration change *between* waypoints, and
  to check collisions continuously (the collision stage's ``Scene.check_path``); MOVJ moves are joint-linear;
- joint speeds needed for the demonstrated TCP speeds against the (overridden) limits; singularity and
  joint-limit margins; clearance to the environment and the nozzle's stand-off over the glass; the TCP path
  (FK of the joint solutions, interpolated as MOVL) against the CAD path.

The modules, in the order of the steps: ``model`` (the data), ``setup`` (the cell's robot and scene),
``ik``, ``checks`` (the per-configuration checks ``validate`` shares), ``program`` (:func:`plan_program`,
:func:`replan`), ``collision_checks``, ``path_checks``. A program becomes a job in the INFORM stage
(:func:`hp6glue.inform.program_to_job`, :func:`hp6glue.inform.save_program`), never unless every check
passed or it is forced. :func:`score_fidelity` (:mod:`hp6glue.fidelity`) scores a program against a
demonstration's ground truth.
"""

from __future__ import annotations

from ..checks import Check
from ..fidelity import Fidelity, score_fidelity
from ..motion import interpolate_movl
from .model import MOVJ, MOVL, RobotProgram
from .program import plan_program, replan
from .setup import build_scene, robot_for_cell

__all__ = [
    "MOVJ",
    "MOVL",
    "Check",
    "Fidelity",
    "RobotProgram",
    "build_scene",
    "interpolate_movl",
    "plan_program",
    "replan",
    "robot_for_cell",
    "score_fidelity",
]
