"""The cell's robot and collision scene, as every stage that plans, checks or shows the cell builds them:
one :func:`robot_for_cell` (the kinematics stage's robot with the cell's limit overrides) and
:func:`build_scene`."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from ..collision import Scene, Tool
from ..errors import InputError
from ..robot import Robot

if TYPE_CHECKING:
    from ..cell import Cell

__all__ = ["build_scene", "robot_for_cell"]


def robot_for_cell(cell: Cell) -> Robot:
    """The cell's robot (kinematics stage) with the cell's joint-limit and speed overrides applied."""
    if cell.robot.model == "motoman_hp6":
        robot = Robot.hp6()
    elif cell.robot.urdf is not None:
        robot = Robot.from_urdf(cell.robot.urdf)
    else:
        raise InputError(
            f"[robot] model {cell.robot.model!r} needs a urdf", path=cell.path, field="robot.urdf"
        )
    lim = cell.limits
    if lim.joint_min is not None or lim.joint_max is not None or lim.joint_speed is not None:
        robot.set_limits(lower=lim.joint_min, upper=lim.joint_max, velocity=lim.joint_speed)
    return robot


def build_scene(cell: Cell, robot: Robot) -> tuple[Scene, str, str]:
    """The collision stage's scene for the cell: robot, gun, glass and environment, in the base frame R.

    Returns
    -------
    (Scene, gun body name, nozzle body name)
    """
    scene = Scene(robot)
    tool = Tool.glue_gun()
    if cell.tool.mesh is not None:
        tool = dataclasses.replace(tool, body_mesh=cell.tool.mesh, scale=cell.tool.mesh_unit_m)
    body, nozzle = scene.attach_tool(tool)
    T_R_F = np.linalg.inv(cell.robot.T_world_base)
    for obj in cell.environment:
        T = T_R_F @ obj.T_world_object
        if obj.kind == "box":
            scene.add_box(obj.name, obj.size, pose=T)
        elif obj.kind == "cylinder":
            scene.add_cylinder(obj.name, obj.size[0], obj.size[1], pose=T)
        elif obj.kind == "sphere":
            scene.add_sphere(obj.name, obj.size[0], pose=T)
        else:
            scene.add_mesh(obj.name, obj.mesh, pose=T, scale=obj.mesh_unit_m)
    if cell.workpiece.mesh is not None:
        scene.add_mesh("glass", cell.workpiece.mesh, pose=cell.T_base_work, scale=cell.workpiece.mesh_unit_m)
        scene.set_clearance(nozzle, "glass", cell.limits.nozzle_standoff)
    return scene, body, nozzle
