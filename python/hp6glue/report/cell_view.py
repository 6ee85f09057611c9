"""The cell's 3D view for the report, gathered from the stages: the robot posed at joint solutions (its link
meshes from the kinematics stage), the glue gun, the glass, the environment, bead paths and waypoint frames,
as the report's plain :class:`~hp6glue.report.model.Scene`."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..meshes import read_trimesh
from .model import Scene, SceneMesh

if TYPE_CHECKING:
    from ..cell import Cell
    from ..robot import Robot

__all__ = ["HOME_Q", "cell_meshes", "cell_scene", "robot_meshes", "robot_scene", "tool_mesh"]

ROBOT_COLOR = "#1f5fa8"  # Yaskawa blue
TOOL_COLOR = "#555a60"
MAX_SCENE_POSES = 400  # the slider's resolution; more poses only make the page heavier


#: A pose that shows the robot clear of the table: arm up, gun pointing down (rad).
HOME_Q = np.radians([0.0, 0.0, 0.0, 0.0, -90.0, 0.0])
ENV_COLORS = {"table": "#8b6f47", "fixture": "#5f6b78"}


def robot_meshes(robot: Robot, color: str = ROBOT_COLOR) -> tuple[list[SceneMesh], list[int]]:
    """The robot's link meshes for the 3D view and, for each, the row of ``robot.link_poses`` it follows.

    Parameters
    ----------
    robot : hp6glue.Robot
        Its ``collision_geometry()`` gives each link's mesh file (or primitive), scale and origin.
    """
    import trimesh

    names = robot.link_names
    meshes, rows = [], []
    for g in robot.collision_geometry():
        kind = g["type"]
        if kind == "mesh":
            m = read_trimesh(g["mesh_path"], np.asarray(g["scale"], dtype=float))
        elif kind == "box":
            m = trimesh.creation.box(extents=np.asarray(g["size"], dtype=float))
        elif kind == "cylinder":
            r, h = float(g["size"][0]), float(g["size"][1])
            m = trimesh.creation.cylinder(radius=r, height=h, sections=24)
        elif kind == "sphere":
            m = trimesh.creation.icosphere(radius=float(g["size"][0]), subdivisions=2)
        else:
            continue
        meshes.append(
            SceneMesh(g["link"], m.vertices, m.faces, color, 1.0, np.asarray(g["origin"], dtype=float))
        )
        rows.append(names.index(g["link"]))
    return meshes, rows


def _subsample(n: int, limit: int = MAX_SCENE_POSES) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, limit)).round().astype(int)) if n else np.zeros(0, int)


def robot_scene(
    robot: Robot,
    q: np.ndarray,
    T_world_base: np.ndarray,
    T_flange_tcp: np.ndarray | None = None,
    tool_mesh: SceneMesh | None = None,
    labels: Sequence[str] | None = None,
    static: Sequence[SceneMesh] = (),
    beads: Sequence[np.ndarray] = (),
    waypoint_frames: np.ndarray | None = None,
) -> Scene:
    """The 3D view of a robot posed at joint solutions ``q`` (K, dof) rad, with the static cell.

    ``tool_mesh`` (its ``T_world_mesh`` read as ``T_flange_mesh``) is attached to the flange frame.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    keep = _subsample(len(q))
    q = q[keep]
    labels = [labels[i] for i in keep] if labels is not None else [f"pose {i + 1}" for i in keep]
    T_world_base = np.asarray(T_world_base, dtype=float)
    links = T_world_base @ robot.link_poses(q)  # (K, L, 4, 4)
    flange = T_world_base @ robot.fk(q, "tool0")  # (K, 4, 4)
    tcp = flange @ (np.eye(4) if T_flange_tcp is None else np.asarray(T_flange_tcp, dtype=float))
    meshes, rows = robot_meshes(robot)
    poses = links[:, rows]
    if tool_mesh is not None:
        meshes.append(tool_mesh)
        poses = np.concatenate([poses, flange[:, None]], axis=1)
    # Joint origins for the stick-figure fallback and for framing the view.
    points = np.concatenate([links[:, :, :3, 3], tcp[:, None, :3, 3]], axis=1)
    return Scene(
        meshes=list(static),
        beads=list(beads),
        robot_points=points,
        tool_poses=tcp,
        waypoint_frames=np.zeros((0, 4, 4)) if waypoint_frames is None else waypoint_frames,
        pose_labels=labels,
        robot_meshes=meshes,
        link_poses=poses,
    )


def _trimesh_to_scene(name: str, m: Any, color: str, opacity: float, T: np.ndarray) -> SceneMesh:
    return SceneMesh(name, np.asarray(m.vertices), np.asarray(m.faces), color, opacity, T)


def cell_meshes(cell: Cell, glass_mesh: str | os.PathLike[str] | None = None) -> list[SceneMesh]:
    """The static cell for the 3D view: environment objects (table, fixture, ...) and the glass, in the world."""
    import trimesh

    out = []
    for obj in cell.environment:
        color = ENV_COLORS.get(obj.name, "#7d8a96")
        if obj.kind == "box":
            m = trimesh.creation.box(extents=np.asarray(obj.size, dtype=float))
        elif obj.kind == "cylinder":
            m = trimesh.creation.cylinder(radius=obj.size[0], height=obj.size[1], sections=32)
        elif obj.kind == "sphere":
            m = trimesh.creation.icosphere(radius=obj.size[0], subdivisions=2)
        elif obj.mesh is not None:
            m = read_trimesh(obj.mesh, obj.mesh_unit_m)
        else:
            continue
        out.append(_trimesh_to_scene(obj.name, m, color, 1.0, obj.T_world_object))
    mesh_path = glass_mesh or cell.workpiece.mesh
    if mesh_path is not None:
        m = read_trimesh(mesh_path, cell.workpiece.mesh_unit_m)
        out.append(_trimesh_to_scene("glass", m, "#7fb2d9", 0.55, cell.workpiece.T_world_work))
    return out


def tool_mesh(cell: Cell) -> SceneMesh | None:
    """The glue gun for the 3D view, in the flange frame (the cell's mesh, else the bundled gun)."""
    import trimesh

    if cell.tool.mesh is not None:
        m = read_trimesh(cell.tool.mesh, cell.tool.mesh_unit_m)
        return _trimesh_to_scene("glue gun", m, TOOL_COLOR, 1.0, np.eye(4))
    from ..collision import Tool

    gun = Tool.glue_gun()
    parts = [read_trimesh(p, gun.scale) for p in (gun.body_mesh, gun.nozzle_mesh)]
    return _trimesh_to_scene("glue gun", trimesh.util.concatenate(parts), TOOL_COLOR, 1.0, gun.T_flange_tool)


def cell_scene(
    cell: Cell,
    q: np.ndarray | None = None,
    labels: Sequence[str] | None = None,
    beads_work: Sequence[np.ndarray] = (),
    waypoints_work: np.ndarray | None = None,
    robot: Robot | None = None,
    glass_mesh: str | os.PathLike[str] | None = None,
) -> Scene:
    """The cell's 3D view: robot at joint solutions ``q`` (K, 6) rad (default: a home pose), glass,
    environment, bead paths and waypoint tool frames (given in the work frame W)."""
    if robot is None:
        from ..plan import robot_for_cell

        robot = robot_for_cell(cell)
    if q is None or len(q) == 0:  # no joint solution at all (an unreachable program): the home pose
        q, labels = HOME_Q[None], ["home"]
    q = np.asarray(q, dtype=float)
    T_FW = cell.workpiece.T_world_work
    beads = [(T_FW[:3, :3] @ np.asarray(b, dtype=float).T).T + T_FW[:3, 3] for b in beads_work]
    wps = None if waypoints_work is None else T_FW @ np.asarray(waypoints_work, dtype=float)
    return robot_scene(
        robot, q, cell.robot.T_world_base, cell.tool.T_flange_tcp, tool_mesh(cell), labels,
        cell_meshes(cell, glass_mesh), beads, wps,
    )  # fmt: skip
