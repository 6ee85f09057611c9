"""The HTML report and 3D view: what happened and whether the program is safe to run.

Input is plain data (:class:`ReportData`, built by the pipeline or by hand); output is one self-contained
``report.html`` (inline CSS, SVG plots, the 3D view with three.js inlined from a pip package), which works
offline. See docs/report.md.
"""

from .html import render_report, scene_json, three_js_source, write_report
from .model import Check, Curve, Limit, Plot, ReportData, Scene, SceneMesh
from .plots import angle_plots, box_mesh, clearance_plot, joint_plots, singularity_plot, speed_plot

__all__ = [
    "Check",
    "Curve",
    "Limit",
    "Plot",
    "ReportData",
    "Scene",
    "SceneMesh",
    "angle_plots",
    "box_mesh",
    "clearance_plot",
    "joint_plots",
    "render_report",
    "scene_json",
    "singularity_plot",
    "speed_plot",
    "three_js_source",
    "write_report",
]
