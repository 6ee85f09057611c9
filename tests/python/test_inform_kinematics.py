"""RECTAN jobs through the kinematics: each written position, converted back with its RCONF, gives the
joint solution it was written from, to within what the format's rounding (mm 3, deg 4 decimals) moves it."""

from __future__ import annotations

from datetime import datetime

import numpy as np

import hp6glue
from hp6glue.frames import matrix_to_rotvec
from hp6glue.inform import job_from_program, parse_job, poses_to_rectan, rectan_to_poses, write_job


def test_rectan_positions_with_rconf_reproduce_the_joint_solution():
    robot = hp6glue.Robot.hp6()
    lim = robot.limits
    rng = np.random.default_rng(20251212)
    n = 500
    q = rng.uniform(lim.lower, lim.upper, (n, 6))
    T = robot.fk(q)  # T_R_E: tool 0, ROBOT frame
    job = job_from_program(
        "KIN",
        poses_to_rectan(T),
        postype="ROBOT",
        rconf=robot.rconf(q),
        moves="MOVJ",
        joint_speed_pct=10.0,
        tool=0,
        date=datetime(2025, 1, 1),
    )
    back = parse_job(write_job(job, "NX100"))
    flags = back.rconf("C")
    assert flags.shape == (n, 6) and np.array_equal(flags, robot.rconf(q))
    T_back = rectan_to_poses(back.values("C"))

    sols = robot.ik(T_back)
    match = sols.valid & np.all(sols.rconf == flags[:, None, :], axis=2)
    assert match.any(axis=1).all(), "a written position has no IK solution with its RCONF"
    # The matching solution nearest the original (RCONF has no flag for U's second turn: see below).
    dist = np.where(match, np.abs(sols.q - q[:, None, :]).max(axis=2), np.inf)
    k = dist.argmin(axis=1)
    q_back = sols.q[np.arange(n), k]
    np.testing.assert_allclose(robot.fk(q_back), T_back, atol=1e-9)

    # What the rounding should move the joints by, to first order: J^-1 times the pose change.
    twist = np.concatenate(
        [
            T_back[:, :3, 3] - T[:, :3, 3],
            matrix_to_rotvec(T_back[:, :3, :3] @ np.transpose(T[:, :3, :3], (0, 2, 1))),
        ],
        axis=1,
    )
    J = robot.jacobian(q)
    well = np.linalg.cond(J) < 1e3  # away from singularities, where first order holds
    assert well.mean() > 0.9
    dq_expected = np.linalg.solve(J[well], twist[well][:, :, None])[:, :, 0]
    dq = q_back[well] - q[well]
    # The change is the rounding's and nothing else: first order holds to a few % of it (second order).
    residual = np.abs(dq - dq_expected).max(axis=1)
    assert np.all(residual <= 0.05 * np.abs(dq_expected).max(axis=1) + 1e-10), residual.max()
    assert np.abs(dq).max() < 2e-4  # rad (0.011 deg)
    assert np.abs(twist[:, :3]).max() <= 0.5e-6 + 1e-12  # m: mm with 3 decimals
    # Near singularities (the other < 10 %) the same rounding may move some joints more (the Jacobian is
    # ill-conditioned); there the solution still has the written RCONF and reaches the written pose
    # (checked above for all), and that pose is the original to within the rounding:
    assert np.abs(np.rad2deg(np.linalg.norm(twist[:, 3:], axis=1))).max() < 1.5e-4  # deg: 4 decimals

    # Where RCONF is unambiguous, selecting by RCONF alone gives the original solution.
    q_sel, found = sols.select_rconf(flags)
    assert found.all()
    unique = match.sum(axis=1) == 1
    assert unique.mean() > 0.5
    np.testing.assert_allclose(q_sel[unique & well], q[unique & well], atol=2e-4)
    # The only ambiguity: U and U - 360 deg both inside U's range (-175..250 deg) with identical flags.
    for i in np.flatnonzero(~unique):
        cands = sols.q[i, match[i]]
        du = cands[:, None, :] - cands[None, :, :]
        assert np.allclose(np.delete(du, 2, axis=2), 0.0, atol=1e-6)
        assert np.allclose(np.abs(du[..., 2])[~np.eye(len(cands), dtype=bool)], 2 * np.pi, atol=1e-6)
