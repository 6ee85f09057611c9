"""The automatic registration under z-error shapes it does not assume states an uncertainty that covers its
error: the two cases of the shared simulator that it used to get confidently wrong (world 0,
anisotropic z: 0.61 deg off, stated 0.17 deg, not flagged; world 15, polynomial z: 32.8 mm off, stated 3.9 mm),
an independent plane-wave field (field_cases.py), and the residual-structure test on its own."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from hp6glue import sim as worlds_sim
from hp6glue import skill
from hp6glue.skill.model import POSITION_TOL

sys.path.insert(0, str(Path(__file__).parent))
import field_cases as FC
import sim_cases as C


@pytest.fixture(scope="module")
def paths():
    return [skill.dense_path(b, 0.0005, bead=i) for i, b in enumerate(C.example_beads())]


def _register(rec, paths, **kw):
    t, p, _R, ps = skill._demo_arrays(C.demo_of(rec), rec.T_marker_tip)
    return skill.register_demonstration(t, p, paths, p_sensor=ps, **kw)


def _errors(reg, rec):
    """(tilt about the glass-plane axes rad, yaw rad, source position m) of the registration against the truth."""
    T_true = np.linalg.inv(rec.T_source_work)
    xi = skill._xi(reg.T_work_source, T_true)
    return float(np.linalg.norm(xi[:2])), abs(float(xi[2])), float(np.linalg.norm(xi[3:]))


def _world(seed):
    bead = C.example_beads()[0]
    w = worlds_sim.draw_world(seed, bead.points)
    return w.simulate(bead), w.field.z_shape


def _assert_honest(reg, rec, what):
    """The stated uncertainty (3 sigma) covers the error: tilt, yaw and source position; a position beyond 2 mm
    is stated ill-conditioned."""
    tilt, yaw, pos = _errors(reg, rec)
    info = (what, math.degrees(tilt), math.degrees(yaw), pos * 1e3, reg.describe())
    assert tilt <= 3 * reg.axis_uncertainty, info
    n = reg.T_work_source[:3, :3] @ np.array([0.0, 0.0, 1.0])
    assert yaw <= 3 * math.sqrt(n @ reg.covariance[:3, :3] @ n), info
    assert pos <= 3 * reg.translation_uncertainty, info
    if pos > POSITION_TOL:
        assert reg.position_ill_conditioned, info


@pytest.mark.parametrize("seed", [0, 15])
def test_the_formerly_confident_wrong_worlds_state_an_uncertainty_that_covers_them(paths, seed):
    """World 0 (anisotropic z: the three z models agree, all 0.6 deg off; stated 0.17 deg before) and world 15
    (polynomial z: the fit absorbs a 20 mm field as a shift and a tilt and leaves a z model of ~0; 33 mm off,
    stated 3.9 mm before): the stated uncertainty covers the tilt and the source position, world 15 is flagged.
    World 0 is not (0.36 deg stated, the bound 0.5 at one standard deviation: docs/sim.md says why)."""
    rec, shape = _world(seed)
    reg = _register(rec, paths)
    tilt, _yaw, pos = _errors(reg, rec)
    assert tilt > reg.axis_tol, (shape, math.degrees(tilt), reg.describe())
    _assert_honest(reg, rec, shape)
    s = reg.summary()
    assert s["position_ill_conditioned"] and s["z_structure_mm"] > 0.0
    assert reg.axis_uncertainty > 2 * math.radians(0.17)  # what it stated before
    if seed == 15:
        assert pos > 0.02 and reg.flagged and s["flagged"]  # the case this is about: tens of mm off


@pytest.mark.parametrize("seed", [12, 19])
def test_an_independent_plane_wave_field_is_covered(paths, seed):
    """field_cases.py's field (plane-wave x/y and orientation distortion, its own z shapes): the largest
    tilt (seed 12, 2.7 deg) and the largest position error (seed 19, 16 mm) of its 20 cases are covered."""
    rec, field = FC.field_case(seed)
    reg = _register(rec, paths)
    _assert_honest(reg, rec, field.z_shape)
    assert reg.flagged, reg.describe()


def test_the_residual_structure_test_sees_a_z_error_the_models_cannot_fit(paths):
    """A z error that varies across the glass as a saddle (no radial shape has it) added to a clean
    demonstration shows up as residual structure of about its size, and widens the stated tilt; the clean one
    shows next to none."""
    rec = C.random_case(2, tracker=FC.noise_only())
    clean = _register(rec, paths)
    rep = rec.reported
    p_true = rec.marker_position[0][rep.frame]
    c = p_true.mean(axis=0)
    u, v = (p_true[:, 0] - c[0]) / 0.3, (p_true[:, 1] - c[1]) / 0.3
    pos = rep.position.copy()
    dz = 0.004 * (u * v)  # 4 mm at 0.3 m from the centre along both axes
    pos[0][:, 2] += dz
    saddle = _register(dataclasses.replace(rec, reported=dataclasses.replace(rep, position=pos)), paths)
    size = float(np.sqrt(np.mean(dz[np.isfinite(dz)] ** 2)))
    # measured: 1.6 mm RMS added; structure 0.07 mm clean, 0.48 mm with it; axis 0.06 -> 0.32 deg
    assert clean.z_structure < 0.2e-3, clean.z_structure
    assert saddle.z_structure > max(0.2 * size, 4 * clean.z_structure), (size, saddle.z_structure)
    assert saddle.axis_uncertainty > 3 * clean.axis_uncertainty, (clean.describe(), saddle.describe())
