"""hp6glue.skill keeps the names skill.py had before it became a package (issue 16), and its steps' modules
hold what the package docstring says."""

from __future__ import annotations

import hp6glue.skill as skill

# every public name of skill.py (its __all__ and the other module-level names without an underscore)
PUBLIC = {
    "KIND_APPROACH", "KIND_BEAD", "KIND_RETRACT", "Z_MODELS", "Array", "BeadAssociation", "BeadInfo", "DensePath",
    "GunEvent", "PathProfile", "Registration", "TiltEstimate", "ToolPath", "angles_to_matrix", "apply_adjustments",
    "associate", "bead_span_from_trigger", "dense_path", "estimate_path_offset", "estimate_tilt_error",
    "fit_waypoint_orientations", "matrix_to_angles", "orientation_profile", "path_frames", "reduce_waypoints",
    "register_demonstration", "speed_profile", "transfer_skill", "z_basis",
}  # fmt: skip


def test_the_public_names_of_skill_py_are_kept():
    assert PUBLIC <= set(dir(skill))
    assert set(skill.__all__) == PUBLIC


def test_each_name_lives_in_its_step_module():
    where = {
        "register_demonstration": "registration",
        "associate": "association",
        "estimate_tilt_error": "tilt",
        "speed_profile": "profile",
        "reduce_waypoints": "waypoints",
        "transfer_skill": "transfer",
        "ToolPath": "model",
        "angles_to_matrix": "angles",
    }
    for name, module in where.items():
        assert getattr(skill, name).__module__ == f"hp6glue.skill.{module}"
