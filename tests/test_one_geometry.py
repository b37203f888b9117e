"""The chain's geometry is written three times besides Pinocchio, the judge: compiled
(``hretr_bench/core.py``, every compiled path's), in NumPy (``hretr_bench/geometry.py``,
the reference) and in CasADi (``solvers/_nlp.py``, every NLP's). Each is held here equal to
Pinocchio's placements by one test; the legs and margins built on the compiled one are held
equal to the NumPy evaluator in ``tests/test_margins.py``."""

import numpy as np
import pinocchio as pin
import pytest

from hretr_bench import Robot
from hretr_bench import geometry as geo
from hretr_bench.core import frames_and_points
from hretr_bench.margins import judge_many

ROBOTS = [Robot.paper(), Robot.uniform(9, twist_rad=0.7)]
IDS = ["paper", "uniform9"]


def _pinocchio(robot: Robot, q):
    """Pinocchio's base frames B_k, moving frames F_k (n, 3, 3), centres P_0..P_n and end
    normal at q: module k's joints are ``module<k>_y`` at P_k, turned by B_k Ry(phi_y),
    and ``module<k>_x``, turned by F_k."""
    model, data = robot.model, robot.data
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacement(model, data, robot.end_frame_id)
    B, F, P = [], [], [np.zeros(3)]
    for k in range(robot.n_modules):
        y = data.oMi[model.getJointId(f"module{k + 1}_y")]
        B.append(y.rotation @ geo.rot_y(-q[2 * k]))
        F.append(data.oMi[model.getJointId(f"module{k + 1}_x")].rotation.copy())
        P.append(y.translation.copy())
    return np.array(B), np.array(F), np.array(P), data.oMf[robot.end_frame_id].rotation[:, 2]


def _configurations(robot: Robot, rng) -> np.ndarray:
    return np.vstack([rng.uniform(-1.2, 1.2, (30, robot.nq)), np.zeros((1, robot.nq))])


@pytest.mark.parametrize("robot_", ROBOTS, ids=IDS)
def test_the_compiled_core_is_pinocchio(robot_, rng):
    # the chain every compiled path walks (core.frames_and_points), and the judge's walk
    # with the margins (core.chain_worst, through the batch judge), both leg-frame models
    Q = _configurations(robot_, rng)
    n = robot_.n_modules
    Bs, Fs, P = np.empty((n, 3, 3)), np.empty((n, 3, 3)), np.empty((n + 1, 3))
    for q in Q:
        B_pin, F_pin, P_pin, normal = _pinocchio(robot_, q)
        frames_and_points(q, robot_.arrays, Bs, Fs, P)
        np.testing.assert_allclose(Bs, B_pin, atol=1e-13)
        np.testing.assert_allclose(Fs, F_pin, atol=1e-13)
        np.testing.assert_allclose(P, P_pin, atol=1e-13)
    for model in ("chain", "paper"):
        robot = robot_.with_leg_frames(model)
        N = len(Q)
        tips, normals, worst, scratch = np.empty((N, 3)), np.empty((N, 3)), np.empty(N), np.empty(N)
        judge_many(Q, robot.arrays, tips, tips, False, tips, normals, worst, scratch, scratch)
        for i, q in enumerate(Q):
            _, _, P_pin, normal = _pinocchio(robot, q)
            np.testing.assert_allclose(tips[i], P_pin[-1], atol=1e-13)
            np.testing.assert_allclose(normals[i], normal, atol=1e-13)


@pytest.mark.parametrize("robot_", ROBOTS, ids=IDS)
def test_the_numpy_reference_is_pinocchio(robot_, rng):
    Q = _configurations(robot_, rng)
    B_all, F_all = geo.chain_frames(Q, robot_.twists_rad)
    tips, ends = geo.tips_and_normals(Q, robot_.twists_rad, robot_.link_lengths_m)
    normals = geo.chain_normals(Q, robot_.twists_rad)
    for i, q in enumerate(Q):
        B_pin, F_pin, P_pin, normal = _pinocchio(robot_, q)
        B, F = geo.chain_frames(q, robot_.twists_rad)
        np.testing.assert_allclose(B, B_pin, atol=1e-13)
        np.testing.assert_allclose(F, F_pin, atol=1e-13)
        # one configuration and a batch of them are the same walk, to the bit
        np.testing.assert_array_equal(B_all[i], B)
        np.testing.assert_array_equal(F_all[i], F)
        np.testing.assert_allclose(
            geo.points_from_frames(B, robot_.link_lengths_m), P_pin, atol=1e-13
        )
        np.testing.assert_allclose(tips[i], P_pin[-1], atol=1e-13)
        np.testing.assert_allclose(ends[i], normal, atol=1e-13)
        np.testing.assert_allclose(normals[i, 1:], F_pin[:, :, 2], atol=1e-13)
        np.testing.assert_array_equal(normals[i, 0], [0.0, 0.0, 1.0])


@pytest.mark.parametrize("robot_", ROBOTS, ids=IDS)
def test_the_casadi_chain_is_pinocchio(robot_, rng):
    ca = pytest.importorskip("casadi")
    from hretr_bench.solvers import _nlp  # noqa: PLC0415 - CasADi

    q = ca.SX.sym("q", robot_.nq)
    placements = _nlp.casadi_placements(robot_.model, q)
    R_end, p_end = _nlp.casadi_fk(robot_.model, robot_.end_frame_id, q, placements)
    outputs = [
        ca.vertcat(*[ca.vec(R) for R, _ in placements]),
        ca.vertcat(*[p for _, p in placements]),
    ]
    f = ca.Function("f", [q], [*outputs, R_end, p_end])
    model, data = robot_.model, robot_.data
    for qv in _configurations(robot_, rng):
        R_all, p_all, R, p = (np.array(v) for v in f(qv))
        pin.forwardKinematics(model, data, qv)
        pin.updateFramePlacement(model, data, robot_.end_frame_id)
        for j in range(model.njoints):
            want = data.oMi[j]
            got_R = R_all[9 * j : 9 * j + 9].reshape(3, 3, order="F")
            np.testing.assert_allclose(got_R, want.rotation, atol=1e-13)
            np.testing.assert_allclose(p_all[3 * j : 3 * j + 3, 0], want.translation, atol=1e-13)
        np.testing.assert_allclose(R, data.oMf[robot_.end_frame_id].rotation, atol=1e-13)
        np.testing.assert_allclose(p[:, 0], data.oMf[robot_.end_frame_id].translation, atol=1e-13)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_paper_frame_of_a_normal_along_y_is_guarded_in_every_copy(sign):
    """A(n) = Ry(atan2(n_x, n_z)) Rx(-asin n_y) is singular at n = +-e_y, where atan2(0, 0)
    is taken as 0 by the compiled, NumPy and CasADi copies alike: a finite rotation that
    turns e_z onto n, the limit of A along n = (0, +-cos e, sin e) as e -> 0."""
    ca = pytest.importorskip("casadi")
    from hretr_bench.core import direction_frame  # noqa: PLC0415 - numba
    from hretr_bench.solvers import _nlp  # noqa: PLC0415 - CasADi

    n = np.array([0.0, sign, 0.0])
    numpy_A = geo.normal_frames(n)
    compiled_A = np.array(direction_frame(*n)).reshape(3, 3)
    casadi_A = np.array(ca.Function("A", [], [_nlp._normal_frame(ca.DM(n))])()["o0"])
    for A in (numpy_A, compiled_A, casadi_A):
        assert np.all(np.isfinite(A))
        np.testing.assert_allclose(A @ A.T, np.eye(3), atol=1e-15)
        np.testing.assert_allclose(A[:, 2], n, atol=1e-15)
    np.testing.assert_array_equal(casadi_A, compiled_A)  # both by square roots
    np.testing.assert_allclose(compiled_A, numpy_A, atol=1e-15)  # cos(asin 1) is 6e-17
    near = geo.normal_frames(np.array([0.0, sign * np.cos(1e-9), np.sin(1e-9)]))
    np.testing.assert_allclose(near, numpy_A, atol=1e-8)
