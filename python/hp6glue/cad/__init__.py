"""CAD stage: the bead path from the window's DXF (ezdxf) projected onto the glass mesh (trimesh), in the
work frame W (DXF x-y plane, glass surface near z = 0, bead side +z), as :class:`BeadPath` objects.

Entry point: :func:`read_bead_path`. The bundled example window is :func:`example_window` (files) and
:func:`example_bead` (its bead path).
See docs/cad.md.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Unpack

from .beadpath import BeadPath
from .chain import Gap, chain_pieces
from .contour import Contour
from .project import GlassMesh, ProjectionMiss
from .read import BeadOptions, contours_from_dxf, project_contour, read_bead_path

__all__ = [
    "BeadPath",
    "Contour",
    "Gap",
    "GlassMesh",
    "ProjectionMiss",
    "chain_pieces",
    "contours_from_dxf",
    "example_bead",
    "example_window",
    "project_contour",
    "read_bead_path",
]


def example_bead(**options: Unpack[BeadOptions]) -> BeadPath:
    """The bundled example window's bead (layer BEAD, starting at its marker), projected onto its glass.

    ``options`` are those of :func:`read_bead_path` (e.g. ``chord_tol``, ``direction``).
    """
    files = example_window()
    options.setdefault("start", "marker")
    return read_bead_path(files["dxf"], files["mesh"], layer="BEAD", **options)[0]


def example_window() -> dict[str, Path]:
    """Paths of the bundled example window (see ``data/example/README.md``).

    Returns
    -------
    dict
        ``mesh``: the glass (binary STL, metres, W frame); ``dxf``: the drawing (mm, layers GLASS_EDGE, BEAD,
        BEAD_START); ``info``: the generator's parameters (JSON).
    """
    base = Path(str(resources.files("hp6glue") / "data" / "example"))
    return {"mesh": base / "window_glass.stl", "dxf": base / "window.dxf", "info": base / "window.json"}
