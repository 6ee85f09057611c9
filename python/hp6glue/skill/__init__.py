"""Skill transfer: one demonstration + the CAD bead paths + the cell -> a :class:`ToolPath`.

Positions come from the CAD (the tracker's z error reaches 60 mm); the gun's orientation relative to the
path (work, travel and spin angles) and the speed along the path come from the worker.

Steps (each a public function, composed by :func:`transfer_skill`):

1. :func:`register_demonstration` -- ``T_work_source``: from a calibration when given, otherwise estimated
   from the demonstration by a robust point-to-curve alignment of the tip trajectory to the CAD path that
   trusts the tracker's x/y and discounts its z (a smooth z bias growing with the source-sensor distance is
   estimated with the pose). Fails clearly when the demonstration does not follow the path.
2. :func:`associate` -- every sample -> arclength on a bead, monotone in time; the bead's start and end
   (the gun moving along the path) are told apart from the approach, pauses and lead-out.
3. :func:`orientation_profile` / :func:`speed_profile` -- the demonstrated gun orientation in the path frame
   as (work, travel, spin) and the speed along the path, as functions of arclength, smoothed with zero phase.
4. :func:`reduce_waypoints` -- the fewest waypoints such that MOVL interpolation between them stays within
   the position tolerance of the CAD path, the angle tolerance of the orientation profile and the speed
   tolerance of the speed profile.
5. Approach and retract along the tool axis, gun on/off events with the configured lead and lag.

Frames and angles follow ``docs/conventions.md``: path frame P = (t, -n x t, -n); ``R_P_T = Ry(travel) @
Rx(work) @ Rz(spin)``. This package never imports :mod:`hp6glue.plan`.

Modules, in the order of the steps: :mod:`.model` (the data handed between steps), :mod:`.angles`,
:mod:`.paths` (the dense CAD path), :mod:`.aligner`, :mod:`.uncertainty` and :mod:`.registration` (step 1),
:mod:`.association` (2), :mod:`.tilt` and :mod:`.corrections` (the tracker's slow errors), :mod:`.profile`
(3), :mod:`.waypoints` (4), :mod:`.beads` (3 to 5 for one bead) and :mod:`.transfer` (the composition). The
package opens no files and holds no rotation math of its own: the caller passes the Calibration, rotations go
through :mod:`hp6glue.frames`.

The automatic registration stays here rather than in :mod:`hp6glue.calibrate`: it fits the demonstration to
the skill stage's dense CAD path (:class:`DensePath`, :func:`paths._lateral`, shared with the association)
and returns the :class:`Registration` the :class:`ToolPath` carries; the calibrate stage comes before the CAD
and skill stages, so it could not import them.
"""

from __future__ import annotations

from .aligner import _xi as _xi  # for the tests (test_skill_registration.py), not the API
from .angles import angles_to_matrix, matrix_to_angles, path_frames
from .association import associate, bead_span_from_trigger
from .model import (
    KIND_APPROACH,
    KIND_BEAD,
    KIND_RETRACT,
    Z_MODELS,
    Array,
    BeadAssociation,
    BeadInfo,
    DensePath,
    GunEvent,
    PathProfile,
    Registration,
    ToolPath,
    z_basis,
)
from .paths import dense_path
from .profile import apply_adjustments, orientation_profile, speed_profile
from .registration import register_demonstration
from .tilt import TiltEstimate, estimate_path_offset, estimate_tilt_error
from .transfer import _demo_arrays as _demo_arrays  # for the tests, not the API
from .transfer import transfer_skill
from .waypoints import fit_waypoint_orientations, reduce_waypoints

__all__ = [
    "KIND_APPROACH",
    "KIND_BEAD",
    "KIND_RETRACT",
    "Z_MODELS",
    "Array",
    "BeadAssociation",
    "BeadInfo",
    "DensePath",
    "GunEvent",
    "PathProfile",
    "Registration",
    "TiltEstimate",
    "ToolPath",
    "angles_to_matrix",
    "apply_adjustments",
    "associate",
    "bead_span_from_trigger",
    "dense_path",
    "estimate_path_offset",
    "estimate_tilt_error",
    "fit_waypoint_orientations",
    "matrix_to_angles",
    "orientation_profile",
    "path_frames",
    "reduce_waypoints",
    "register_demonstration",
    "speed_profile",
    "transfer_skill",
    "z_basis",
]
