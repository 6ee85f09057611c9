"""hp6glue.frames against SciPy's Rotation (an independent implementation), round trips, the paper's
equations, and the frame chain."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from hp6glue import frames

N = 100_000
TOL = 1e-12


def random_angles(n: int, seed: int) -> np.ndarray:
    """n random (az, el, roll) triples in degrees, a fifth within 1e-9..1e-3 rad of gimbal lock."""
    rng = np.random.default_rng(seed)
    aer = Rotation.random(n, random_state=rng).as_euler("ZYX")
    k = n // 5
    aer[:k, 1] = np.sign(rng.standard_normal(k)) * (np.pi / 2 - 10.0 ** rng.uniform(-9, -3, k))
    return np.rad2deg(aer)


@pytest.fixture(scope="module")
def aer() -> np.ndarray:
    return random_angles(N, 1)


@pytest.fixture(scope="module")
def rots(aer) -> Rotation:
    return Rotation.from_euler("ZYX", aer, degrees=True)


def test_polhemus_to_matrix_matches_scipy(aer, rots):
    np.testing.assert_allclose(frames.polhemus_to_matrix(aer), rots.as_matrix(), atol=TOL, rtol=0)


def test_motoman_to_matrix_matches_scipy_extrinsic_xyz(aer):
    rxyz = aer[:, ::-1]  # the same three angles relabelled: (rx, ry, rz) = (roll, el, az)
    ref = Rotation.from_euler("xyz", rxyz, degrees=True)  # extrinsic x, y, z: R = Rz @ Ry @ Rx
    np.testing.assert_allclose(frames.motoman_to_matrix(rxyz), ref.as_matrix(), atol=TOL, rtol=0)


@pytest.mark.filterwarnings("ignore:Gimbal lock")  # SciPy warns about its own near-lock cases
def test_matrix_to_euler_reproduces_matrix_and_matches_scipy_away_from_lock(rots):
    R = rots.as_matrix()
    with np.errstate(all="ignore"):
        aer = frames.matrix_to_polhemus(R)
        rxyz = frames.matrix_to_motoman(R)
    np.testing.assert_allclose(frames.polhemus_to_matrix(aer), R, atol=TOL, rtol=0)
    np.testing.assert_allclose(frames.motoman_to_matrix(rxyz), R, atol=TOL, rtol=0)
    np.testing.assert_array_equal(rxyz, aer[:, ::-1])  # the same three angles, relabelled
    # Away from gimbal lock the angles themselves are well conditioned and must equal SciPy's.
    ref = rots.as_euler("ZYX")
    far = np.cos(ref[:, 1]) > 0.05
    assert far.sum() > 0.7 * N
    np.testing.assert_allclose(np.deg2rad(aer[far]), ref[far], atol=TOL, rtol=0)
    assert np.all(np.abs(aer[:, 1]) <= 90.0) and np.all(np.abs(aer[:, [0, 2]]) <= 180.0)


def test_matrix_to_quat_matches_scipy(rots):
    q = frames.matrix_to_quat(rots.as_matrix())
    ref = rots.as_quat(scalar_first=True)
    ref *= np.where(ref[:, :1] < 0, -1.0, 1.0)
    assert np.all(q[:, 0] >= 0)
    # At w == 0 both signs are canonical; compare up to sign there.
    sign = np.where(np.sum(q * ref, axis=1) < 0, -1.0, 1.0)[:, None]
    np.testing.assert_allclose(q, ref * sign, atol=TOL, rtol=0)


def test_quat_to_matrix_matches_scipy(rots):
    q = rots.as_quat(scalar_first=True)
    np.testing.assert_allclose(frames.quat_to_matrix(q), rots.as_matrix(), atol=TOL, rtol=0)
    # Not normalised on input: normalised first, like SciPy.
    np.testing.assert_allclose(frames.quat_to_matrix(q[:100] * 3.0), rots[:100].as_matrix(), atol=TOL, rtol=0)


def test_rotvec_matches_scipy(rots):
    v = frames.matrix_to_rotvec(rots.as_matrix())
    ref = rots.as_rotvec()
    # At exactly pi the axis sign is free; SciPy and we agree except on a measure-zero set.
    np.testing.assert_allclose(v, ref, atol=TOL, rtol=0)
    np.testing.assert_allclose(frames.rotvec_to_matrix(ref), rots.as_matrix(), atol=TOL, rtol=0)
    np.testing.assert_allclose(frames.quat_to_rotvec(rots.as_quat(scalar_first=True)), ref, atol=TOL, rtol=0)
    q = frames.rotvec_to_quat(ref)
    np.testing.assert_allclose(frames.quat_to_matrix(q), rots.as_matrix(), atol=TOL, rtol=0)


def test_round_trips_exact(rots):
    R = rots.as_matrix()
    np.testing.assert_allclose(frames.quat_to_matrix(frames.matrix_to_quat(R)), R, atol=TOL, rtol=0)
    np.testing.assert_allclose(frames.rotvec_to_matrix(frames.matrix_to_rotvec(R)), R, atol=TOL, rtol=0)
    q = rots.as_quat(scalar_first=True)
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    back = frames.matrix_to_quat(frames.quat_to_matrix(q))
    sign = np.where(np.sum(q * back, axis=1) < 0, -1.0, 1.0)[:, None]
    np.testing.assert_allclose(back * sign, q, atol=TOL, rtol=0)


angle = st.floats(-180.0, 180.0, allow_nan=False)
near_lock = st.one_of(
    st.floats(-90.0, 90.0),
    st.sampled_from([90.0, -90.0]),
    st.floats(89.999999, 90.0),
    st.floats(-90.0, -89.999999),
)


@settings(max_examples=2000, deadline=None)
@given(az=angle, el=near_lock, roll=angle)
def test_property_euler_round_trip_including_gimbal_lock(az, el, roll):
    R = frames.polhemus_to_matrix([az, el, roll])
    ref = Rotation.from_euler("ZYX", [az, el, roll], degrees=True).as_matrix()
    np.testing.assert_allclose(R, ref, atol=TOL, rtol=0)
    back = frames.matrix_to_polhemus(R)
    np.testing.assert_allclose(frames.polhemus_to_matrix(back), R, atol=TOL, rtol=0)
    np.testing.assert_allclose(frames.motoman_to_matrix(frames.matrix_to_motoman(R)), R, atol=TOL, rtol=0)
    np.testing.assert_allclose(frames.quat_to_matrix(frames.matrix_to_quat(R)), R, atol=TOL, rtol=0)


def test_gimbal_lock_canonical_solution():
    for el in (90.0, -90.0):
        R = frames.polhemus_to_matrix([40.0, el, 25.0])
        az, el2, roll = frames.matrix_to_polhemus(R)
        assert roll == pytest.approx(0.0, abs=1e-9)
        assert el2 == pytest.approx(el, abs=1e-9)
        # Only az -+ roll is defined at lock: 40 - 25 for el = +90, 40 + 25 for el = -90.
        assert az == pytest.approx(40.0 - 25.0 if el > 0 else 40.0 + 25.0, abs=1e-9)
        np.testing.assert_allclose(frames.polhemus_to_matrix([az, el2, roll]), R, atol=TOL)


def paper_eq1(psi, theta, phi):
    """Eq. (1) of Babcinschi et al. exactly as printed (second row with two flipped signs)."""
    c, s = np.cos, np.sin
    return np.array(
        [
            [
                c(psi) * c(theta),
                c(psi) * s(theta) * s(phi) - s(psi) * c(phi),
                c(psi) * s(theta) * c(phi) + s(psi) * s(phi),
            ],
            [
                s(psi) * c(theta),
                -s(psi) * s(theta) * s(phi) + c(psi) * c(phi),
                -s(psi) * s(theta) * c(phi) - c(psi) * s(phi),
            ],
            [-s(theta), c(theta) * s(phi), c(theta) * c(phi)],
        ]
    )


def paper_eq2(phi, theta, psi):
    """Eq. (2): fixed-axis X-Y-Z angles (phi about x, theta about y, psi about z)."""
    c, s = np.cos, np.sin
    return np.array(
        [
            [
                c(psi) * c(theta),
                c(psi) * s(theta) * s(phi) - s(psi) * c(phi),
                c(psi) * s(theta) * c(phi) + s(psi) * s(phi),
            ],
            [
                s(psi) * c(theta),
                s(psi) * s(theta) * s(phi) + c(psi) * c(phi),
                s(psi) * s(theta) * c(phi) - c(psi) * s(phi),
            ],
            [-s(theta), c(theta) * s(phi), c(theta) * c(phi)],
        ]
    )


def test_paper_eq1_as_printed_is_not_a_rotation_but_eq2_is_the_polhemus_matrix():
    psi, theta, phi = np.deg2rad([30.0, 20.0, 10.0])
    M1 = paper_eq1(psi, theta, phi)
    M2 = paper_eq2(phi, theta, psi)
    orth1 = np.abs(M1.T @ M1 - np.eye(3)).max()
    # Eq. (1) as printed at (30, 20, 10) deg: max |M1^T M1 - I| = 0.278 and det = 0.942, so it is not a
    # rotation; it differs from eq. (2) by 2 s(psi) s(theta) c(phi) = 0.337 in entry (1, 2).
    assert orth1 == pytest.approx(0.27834, abs=1e-4)
    assert np.linalg.det(M1) == pytest.approx(0.94151, abs=1e-4)
    assert np.abs(M1 - M2).max() == pytest.approx(2 * np.sin(psi) * np.sin(theta) * np.cos(phi), abs=1e-15)
    with pytest.raises(ValueError, match="not a rotation"):
        frames.check_rotation(M1)
    # Eq. (2) is orthonormal and equals the LIBERTY attitude matrix for the same three angles.
    assert np.abs(M2.T @ M2 - np.eye(3)).max() < 1e-15
    polhemus = frames.polhemus_to_matrix(np.rad2deg([psi, theta, phi]))
    motoman = frames.motoman_to_matrix(np.rad2deg([phi, theta, psi]))
    np.testing.assert_allclose(polhemus, M2, atol=1e-15)
    np.testing.assert_allclose(motoman, M2, atol=1e-15)
    # Over many random angles eq. (1) never is orthonormal unless psi*theta*phi terms vanish.
    rng = np.random.default_rng(3)
    angles = rng.uniform(0.1, 1.4, (200, 3))
    errs = [np.abs(paper_eq1(*a).T @ paper_eq1(*a) - np.eye(3)).max() for a in angles]
    assert min(errs) > 1e-3


def test_single_and_batch_shapes():
    assert frames.polhemus_to_matrix([1.0, 2.0, 3.0]).shape == (3, 3)
    assert frames.polhemus_to_matrix(np.zeros((5, 3))).shape == (5, 3, 3)
    assert frames.matrix_to_quat(np.eye(3)).shape == (4,)
    assert frames.matrix_to_quat(np.tile(np.eye(3), (7, 1, 1))).shape == (7, 4)
    assert frames.polhemus_to_matrix(np.zeros((0, 3))).shape == (0, 3, 3)


def test_bad_input_names_argument_and_index():
    with pytest.raises(ValueError, match=r"aer_deg: expected shape \(3\) or \(N, 3\), got \(4,\)"):
        frames.polhemus_to_matrix([1, 2, 3, 4])
    bad = np.zeros((10, 3))
    bad[7, 1] = np.nan
    with pytest.raises(ValueError, match=r"aer_deg\[7\]: not finite"):
        frames.polhemus_to_matrix(bad)
    R = np.tile(np.eye(3), (5, 1, 1))
    R[3, 0, 0] = 1.1
    with pytest.raises(ValueError, match=r"R\[3\]: not a rotation matrix"):
        frames.matrix_to_quat(R)
    R[3] = np.diag([1.0, 1.0, -1.0])  # a reflection is orthonormal but not a rotation
    with pytest.raises(ValueError, match=r"R\[3\]"):
        frames.matrix_to_motoman(R)
    with pytest.raises(ValueError, match=r"q\[1\]: zero quaternion"):
        frames.quat_to_matrix([[1, 0, 0, 0], [0, 0, 0, 0]])
    T = np.tile(np.eye(4), (3, 1, 1))
    T[2, 3, 0] = 1.0
    with pytest.raises(ValueError, match=r"T\[2\]: bottom row"):
        frames.invert(T)


def test_quaternion_continuity_canonical_slerp_average():
    rots = Rotation.from_rotvec(np.linspace(0, 6 * np.pi, 500)[:, None] * np.array([0.0, 0.0, 1.0]))
    q = rots.as_quat(scalar_first=True)
    q[::3] *= -1.0
    cont = frames.quat_continuous(q)
    assert np.all(np.sum(cont[1:] * cont[:-1], axis=1) > 0)
    np.testing.assert_allclose(frames.quat_to_matrix(cont), rots.as_matrix(), atol=TOL)
    can = frames.quat_canonical(q)
    assert np.all(can[:, 0] >= 0)

    rng = np.random.default_rng(5)
    a = Rotation.random(1000, random_state=rng)
    b = Rotation.random(1000, random_state=rng)
    t = rng.uniform(0, 1, 1000)
    ours = frames.quat_slerp(a.as_quat(scalar_first=True), b.as_quat(scalar_first=True), t)
    for i in range(0, 1000, 97):
        ref = Slerp([0, 1], Rotation.concatenate([a[i], b[i]]))([t[i]])
        assert np.abs(frames.quat_to_matrix(ours[i]) - ref.as_matrix()[0]).max() < 1e-12

    cloud = Rotation.from_rotvec(rng.normal(scale=0.2, size=(400, 3))) * Rotation.from_euler(
        "z", 40, degrees=True
    )
    w = rng.uniform(0.1, 2, 400)
    qs = cloud.as_quat(scalar_first=True) * np.where(rng.uniform(size=400) < 0.5, -1, 1)[:, None]
    avg = frames.quat_average(qs, w)
    ref = cloud.mean(weights=w).as_quat(scalar_first=True)
    ref *= np.sign(ref[0])
    np.testing.assert_allclose(avg, ref, atol=1e-12)
    ang = frames.quat_angle(a.as_quat(scalar_first=True), b.as_quat(scalar_first=True))
    np.testing.assert_allclose(ang, (a.inv() * b).magnitude(), atol=1e-12)
    prod = frames.quat_multiply(a.as_quat(scalar_first=True), b.as_quat(scalar_first=True))
    np.testing.assert_allclose(frames.quat_to_matrix(prod), (a * b).as_matrix(), atol=1e-12)


def test_transforms_compose_invert_apply():
    rng = np.random.default_rng(9)
    R = Rotation.random(1000, random_state=rng)
    t = rng.normal(size=(1000, 3))
    T = frames.make_transform(R.as_matrix(), t)
    p = rng.normal(size=(1000, 3))
    np.testing.assert_allclose(frames.apply(T, p), R.apply(p) + t, atol=1e-12)
    np.testing.assert_allclose(
        frames.compose(T, frames.invert(T)), np.tile(np.eye(4), (1000, 1, 1)), atol=1e-12
    )
    np.testing.assert_allclose(frames.compose(T[0], T[1], T[2]), T[0] @ T[1] @ T[2], atol=1e-12)
    np.testing.assert_allclose(frames.apply(T[0], p), (T[0][:3, :3] @ p.T).T + T[0][:3, 3], atol=1e-12)


def test_frame_graph_evaluates_the_papers_chain():
    rng = np.random.default_rng(11)
    T_F_S, T_R_F, T_E_R = (
        frames.make_transform(Rotation.random(random_state=rng).as_matrix(), rng.normal(size=3))
        for _ in range(3)
    )
    g = frames.FrameGraph({("F", "S"): T_F_S, ("R", "F"): T_R_F, ("E", "R"): T_E_R})
    np.testing.assert_allclose(g.get("E", "S"), T_E_R @ T_R_F @ T_F_S, atol=1e-12)
    np.testing.assert_allclose(g.get("S", "E"), np.linalg.inv(T_E_R @ T_R_F @ T_F_S), atol=1e-12)
    assert g.path("E", "S") == ["E", "R", "F", "S"]
    assert "F" in g and "W" not in g
    with pytest.raises(ValueError, match="loop"):
        g.set("E", "S", np.eye(4))
    with pytest.raises(ValueError, match="unknown frame 'W'"):
        g.get("E", "W")
