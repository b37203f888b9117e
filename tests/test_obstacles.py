"""Obstacles: the scene and its checks, the collision model's distances against independent
formulas, the clearance as a limit (judge, Robot.check, the NLP rows), solve(scene=) and
the command line."""

import json

import numpy as np
import pytest

from hretr_bench import Robot, Target, paper, solve, solve_batch
from hretr_bench.cli import main
from hretr_bench.collision import (
    Clearance,
    CollisionModel,
    bodies,
    clearance_of,
    platform_radii,
    with_scene,
)
from hretr_bench.limits import State
from hretr_bench.problem import Problem
from hretr_bench.restarts import policy_starts
from hretr_bench.scene import Obstacle, Scene, rpy_rotation
from hretr_bench.targets import random_configurations
from hretr_bench.validation import InputError

MODEL = CollisionModel()


def _segment_distance(p, a, b):
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t * ab))


def _segments(robot, q):
    """Every link and leg of q as (body index, a, b, radius), from Robot's own geometry."""
    P = robot.points_geometric(q)
    b, a = robot.leg_endpoints(q)
    out = []
    for k in range(robot.n_modules):
        first = 1 + 5 * k
        out.append((first, P[k], P[k + 1], MODEL.link_radius_m))
        out += [(first + 1 + i, b[k, i], a[k, i], MODEL.leg_radius_m) for i in range(3)]
    return out


def _witness_scene(robot, seed=3):
    """A witness (an admissible configuration) and a ball beside the straight chain, away
    from the witness: the straight start collides, the witness is clear."""
    for q in random_configurations(robot, 60, seed):
        P, _ = robot.forward(q)
        side = -P[3, :2] / np.linalg.norm(P[3, :2])
        scene = Scene((Obstacle.sphere(0.05, [0.09 * side[0], 0.09 * side[1], 0.5], name="ball"),))
        if robot.check(q, scene).ok and not robot.check(robot.q_home(), scene).ok:
            return q, scene
    raise AssertionError("no witness")


# ------------------------------------------------------------------ the scene
def test_a_scene_reads_back_what_it_wrote(tmp_path):
    scene = Scene(
        (
            Obstacle.sphere(0.05, [0.3, 0.1, 0.6], name="ball"),
            Obstacle.box([0.4, 0.3, 0.02], [0, 0, 0.5], rpy_rotation([0.1, 0.2, 0.3])),
            Obstacle.capsule(0.03, 0.2, [0.1, 0.2, 0.3]),
            Obstacle.cylinder(0.04, 0.1, [-0.2, 0.0, 0.4]),
            Obstacle.halfspace([0, 0, 2], -0.05),
        )
    )
    assert scene.names == ("ball", "box1", "capsule2", "cylinder3", "halfspace4")
    back = Scene.from_file(scene.save(tmp_path / "s.json"))
    assert back.as_dict() == scene.as_dict()
    np.testing.assert_array_equal(back.obstacles[4].normal, [0, 0, 1])  # normalised
    # rpy in a file is URDF's Rz Ry Rx
    entry = {"kind": "box", "size": [1, 1, 1], "position": [0, 0, 0], "rpy": [0, 0, np.pi / 2]}
    R = Scene.from_dict({"obstacles": [entry]}).obstacles[0].rotation
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def _entry(kind, **fields):
    return {"kind": kind, "name": "b", **fields}


_BALL = {"radius": 0.1, "position": [0, 0, 0]}
_CUBE = {"size": [1, 1, 1], "position": [0, 0, 0]}


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        (_entry("sphere", radius=0.0, position=[0, 0, 0]), "'b'.*> 0"),
        (_entry("sphere", radius=-1, position=[0, 0, 0]), "'b'.*> 0"),
        (_entry("sphere", radius=np.nan, position=[0, 0, 0]), "'b'.*NaN"),
        (_entry("sphere", radius=0.1, position=[0, np.nan, 0]), "'b'.*NaN"),
        (_entry("sphere", radius=0.1, position=[0, 0]), "'b'.*shape"),
        (_entry("sphere", radius=0.1), "'b'.*position"),
        (_entry("cone"), "'b'.*unknown kind 'cone'"),
        (_entry("box", size=[1, 1], position=[0, 0, 0]), "'b'.*shape"),
        (_entry("box", **_CUBE, rotation=np.diag([1, 1, -1]).tolist()), "'b'.*proper rotation"),
        (_entry("box", **_CUBE, rotation=np.diag([2, 1, 1]).tolist()), "'b'.*proper rotation"),
        (_entry("box", **_CUBE, rpy=[0, 0, 0], rotation=np.eye(3).tolist()), "'b'.*not both"),
        (_entry("sphere", **_BALL, colour=1), "'b'.*unknown field.*colour"),
        (_entry("halfspace", normal=[0, 0, 0], offset=0), "'b'.*non-zero"),
        (_entry("halfspace", normal=[0, 0, 1]), "'b'.*offset"),
    ],
)
def test_a_bad_obstacle_is_refused_by_name(entry, message):
    with pytest.raises(InputError, match=message):
        Scene.from_dict({"obstacles": [entry]})


def test_a_bad_scene_is_refused(tmp_path):
    ball = Obstacle.sphere(0.1, [0, 0, 1], name="x")
    with pytest.raises(InputError, match="unique.*'x'"):
        Scene((ball, ball))
    with pytest.raises(InputError, match="obstacles"):
        Scene.from_dict({"spheres": []})
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(InputError, match="not JSON"):
        Scene.from_file(tmp_path / "bad.json")
    with pytest.raises(InputError, match="cannot read"):
        Scene.from_file(tmp_path / "missing.json")
    with pytest.raises(InputError, match="at least one obstacle"):
        Clearance(Scene())
    with pytest.raises(InputError, match="scene must be"):
        solve(Robot.paper(), (0.2, 0.2, 0.9), scene=42)
    with pytest.raises(InputError, match="link_radius_m"):
        CollisionModel(link_radius_m=0.0)


# ------------------------------------------------------------------ the distances
def test_the_bodies_and_their_places(robot):
    found = bodies(robot)
    assert len(found) == 1 + 5 * robot.n_modules
    clearance = Clearance([Obstacle.sphere(0.1, [0, 0, 5])])
    for b, body in enumerate(found):
        assert clearance.place((b, 0)) == (body.module, body.leg)
        assert clearance.detail((b, 0)) == f"{body.name} and obstacle 'sphere0'"
    radii = platform_radii(robot)
    m = robot.modules
    assert radii[0] == m[0].r_base_m and radii[-1] == m[-1].r_moving_m
    assert radii[2] == max(m[1].r_moving_m, m[2].r_base_m)


def test_links_and_legs_are_capsules_between_their_points(any_robot, rng):
    robot = any_robot
    Q = random_configurations(robot, 6, 11)
    centres = rng.uniform([-0.4, -0.4, 0.0], [0.4, 0.4, 1.1], (5, 3))
    radii = rng.uniform(0.02, 0.08, 5)
    scene = Scene(tuple(Obstacle.sphere(r, c) for r, c in zip(radii, centres, strict=True)))
    D = Clearance(scene).values(State(robot, Q))
    for j, q in enumerate(Q):
        for b, a, e, radius in _segments(robot, q):
            for o in range(5):
                expected = _segment_distance(centres[o], a, e) - radius - radii[o]
                assert D[j, b, o] == pytest.approx(expected, abs=1e-9)


def test_platforms_are_cylinders_on_their_normals(robot, rng):
    q = random_configurations(robot, 1, 5)[0]
    P, normals = robot.points(q), robot.platform_normals(q)
    radii, half = platform_radii(robot), 0.5 * MODEL.platform_thickness_m
    for k in range(robot.n_modules + 1):
        # a ball above the platform's face and one beyond its rim, in its plane
        u = np.cross(normals[k], [1.0, 0.0, 0.0])
        u /= np.linalg.norm(u)
        above = P[k] + 0.05 * normals[k]
        beyond = P[k] + (radii[k] + 0.06) * u
        D = Clearance([Obstacle.sphere(0.01, above), Obstacle.sphere(0.01, beyond)]).values(
            State(robot, q)
        )[0]
        b = 0 if k == 0 else 5 * k
        assert D[b, 0] == pytest.approx(0.05 - half - 0.01, abs=1e-9)
        assert D[b, 1] == pytest.approx(0.06 - 0.01, abs=1e-9)


def test_overlap_is_a_negative_distance_and_a_half_space_is_its_lowest_point(robot):
    q = robot.q_home()
    # the straight chain: link k on the z axis; a ball centred on link 3's axis
    z3 = robot.link_lengths_m[:2].sum() + 0.5 * robot.link_lengths_m[2]
    D = Clearance([Obstacle.sphere(0.05, [0, 0, z3])]).values(State(robot, q))[0]
    assert D[11, 0] == pytest.approx(-0.05 - MODEL.link_radius_m, abs=1e-9)
    floor = Clearance([Obstacle.halfspace([0, 0, 1], -0.1)]).values(State(robot, q))[0]
    assert floor[1, 0] == pytest.approx(0.1 - MODEL.link_radius_m, abs=1e-12)  # link 1's cap
    assert floor[0, 0] == pytest.approx(0.1 - 0.5 * MODEL.platform_thickness_m, abs=1e-12)


@pytest.mark.parametrize("kind", ["box", "cylinder", "capsule"])
def test_other_primitives_against_a_dense_sample(kind, robot, rng):
    q = random_configurations(robot, 1, 7)[0]
    R = rpy_rotation(rng.uniform(-1, 1, 3))
    centre = robot.points(q)[3] + np.array([0.12, 0.0, 0.0])
    obstacle = {
        "box": Obstacle.box([0.06, 0.1, 0.04], centre, R),
        "cylinder": Obstacle.cylinder(0.04, 0.1, centre, R),
        "capsule": Obstacle.capsule(0.03, 0.1, centre, R),
    }[kind]
    D = Clearance([obstacle]).values(State(robot, q))[0, :, 0]

    def sdf(p):  # the obstacle's signed distance function, on its own frame
        local = R.T @ (p - centre)
        if kind == "box":
            d = np.abs(local) - np.array([0.03, 0.05, 0.02])
            return np.linalg.norm(np.maximum(d, 0)) + min(d.max(), 0.0)
        if kind == "cylinder":
            d = np.array([np.hypot(local[0], local[1]) - 0.04, abs(local[2]) - 0.05])
            return np.linalg.norm(np.maximum(d, 0)) + min(d.max(), 0.0)
        return _segment_distance(local, np.array([0, 0, -0.05]), np.array([0, 0, 0.05])) - 0.03

    t = np.linspace(0.0, 1.0, 4001)
    for b, a, e, radius in _segments(robot, q):
        sampled = min(sdf(a + s * (e - a)) for s in t) - radius
        if sampled > 1e-3:  # apart: coal's distance is the exact one, at most the sampled
            assert sampled - 1e-4 <= D[b] <= sampled + 1e-9  # one, within its spacing
        elif sampled < -1e-3:  # overlapping: a penetration depth, of its own definition
            assert D[b] < 0
    assert (D < 0).any() and (D > 0).any()  # both cases met


def test_the_nlp_rows_are_the_cores_exact_distances_and_gradients(any_robot, rng):
    """IPOPT's clearance rows (a CasADi callback on the distance core, the scene packed as
    parameters) are every near pair's distance by coal, and CasADi's Jacobian of them the
    core's gradients, for every obstacle kind; a far pair's row is a lower bound of coal's
    distance, beyond the reach of the safety distance, with no gradient."""
    casadi = pytest.importorskip("casadi")
    from hretr_bench.distance import pack_scene, scene_arrays  # noqa: PLC0415
    from hretr_bench.solvers._nlp import ClearanceRows  # noqa: PLC0415

    robot = any_robot
    obstacles = (
        Obstacle.sphere(0.05, [0.25, -0.1, 0.7]),
        Obstacle.capsule(0.03, 0.2, [-0.2, 0.2, 0.4], rpy_rotation([0.3, 0.1, 0.0])),
        Obstacle.box([0.1, 0.3, 0.05], [0.1, 0.2, 0.55], rpy_rotation([0.0, 0.4, 0.2])),
        Obstacle.cylinder(0.04, 0.2, [-0.1, -0.25, 0.6]),
        Obstacle.halfspace(rng.normal(size=3), -0.3),
    )
    scene = Scene(obstacles)
    rows = ClearanceRows(robot, MODEL, len(scene))
    q_sym = casadi.MX.sym("q", robot.nq)
    p_sym = casadi.MX.sym("p", rows.n_params)
    expr = rows(q_sym, p_sym)
    f = casadi.Function("rows", [q_sym, p_sym], [expr, casadi.jacobian(expr, q_sym)])
    flat = pack_scene(scene_arrays(scene))
    core = Clearance(scene).core(robot)
    for q in random_configurations(robot, 4, 2):
        D = Clearance(scene).values(State(robot, q))[0]
        got, J = (np.array(v) for v in f(q, flat))
        got = got.reshape(D.shape)
        _, G = core.every(q)
        G = G.reshape(-1, robot.nq)
        # within the reach of the safety distance a row is the core's exact distance and
        # gradient; beyond, it may be the broad phase's lower bound with no gradient
        near = (got <= rows.far).ravel()
        apart = near & (D > 1e-3).ravel()
        np.testing.assert_allclose(got.ravel()[apart], D.ravel()[apart], atol=1e-7)
        np.testing.assert_allclose(J[near], G[near], atol=1e-12)
        far = ~near
        assert (got.ravel()[far] <= D.ravel()[far] + 1e-9).all()  # conservative
        bounded = far & ~J.any(axis=1) & (got.ravel() < D.ravel() - 1e-6)
        assert bounded.any() and near.any()  # both met
        exact = far & ~bounded
        np.testing.assert_allclose(J[exact], G[exact], atol=1e-12)


# ------------------------------------------------------------------ the clearance as a limit
def test_an_empty_scene_is_no_scene(robot):
    target = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
    for solver in ("fabrik", "dls-qp"):
        plain = solve(robot, target, solver=solver)
        empty = solve(robot, target, solver=solver, scene=Scene())
        np.testing.assert_array_equal(plain.q, empty.q)
        assert plain.status == empty.status and empty.constraints.closest is None
    assert with_scene(robot, Scene()) is robot and with_scene(robot, []) is robot


def test_an_answer_in_collision_is_infeasible_with_its_pair_named(robot):
    target = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
    free = solve(robot, target)
    assert free.converged
    P = free.points
    ball = Obstacle.sphere(0.03, P[3] + np.array([0.0, 0.0, -0.05]), name="ball")
    judged = solve(robot, target, scene=Scene((ball,)), withhold_scene=True)
    np.testing.assert_array_equal(judged.q, free.q)  # the solver was not told
    assert judged.reached and judged.status.value == "infeasible"
    broken = [v for v in judged.constraints.violations if v.kind == "collision"]
    assert broken and all("obstacle 'ball'" in v.detail for v in broken)
    where, distance = judged.constraints.closest
    assert distance < 0 and "'ball'" in where
    assert robot.check(free.q, Scene((ball,))).closest == judged.constraints.closest
    assert "closest pair" in judged.summary()
    data = judged.as_dict()
    assert data["closest_pair"] == where and data["closest_distance_m"] == distance
    batch = solve_batch(
        robot, [target.position], [target.normal], scene=Scene((ball,)), withhold_scene=True
    )
    assert batch.status[0] == "infeasible" and batch.worst_margin[0] < 0


def test_the_optimisers_leave_a_colliding_start(robot):
    q_w, scene = _witness_scene(robot)
    target = Target(robot.end_position(q_w))
    for solver in ("dls-qp", "ipopt"):
        result = solve(robot, target, solver=solver, scene=scene, tol=1e-4)
        assert result.converged, solver
        assert robot.check(result.q, scene).closest[1] >= MODEL.safety_m - 1e-9
    unaware = solve(robot, target, solver="dls-qp", scene=scene, tol=1e-4, withhold_scene=True)
    assert robot.check(unaware.q, scene).ok is unaware.converged


def test_the_restart_starts_are_clear_of_the_scene(robot):
    q_w, scene = _witness_scene(robot)
    judged = with_scene(robot, scene)
    problem = Problem.make(judged, Target(robot.end_position(q_w)), q0=q_w)
    starts = policy_starts(problem, 6, 0)
    assert [label for label, _ in starts][0] == "draw 1"  # the straight start collides
    for _, q in starts:
        assert judged.check(q).ok


def test_after_an_answer_that_collides_the_next_start_is_drawn_away(robot):
    """The policy's restart after a colliding answer is, among its draw and more, the clear
    start whose colliding bodies keep furthest from their obstacles, and is named so."""
    from hretr_bench.restarts import _away, colliding_pairs  # noqa: PLC0415

    q_w, scene = _witness_scene(robot)
    judged = with_scene(robot, scene)
    target = Target(robot.end_position(q_w))
    blind = solve(robot, target, scene=scene, withhold_scene=True)
    pairs = colliding_pairs(judged, blind.q)
    assert len(pairs) and not blind.converged
    core = clearance_of(judged).core(judged)
    drawn = policy_starts(Problem.make(judged, target), 1, 0)[0][1]
    away = _away(judged, drawn, 0, 0, pairs)
    assert core.least(away, core.safety_m) >= core.safety_m  # clear

    def apart(q):
        return core.every(q, gradients=False)[0][pairs[:, 0], pairs[:, 1]].min()

    assert apart(away) >= apart(drawn)
    again = solve(robot, target, scene=scene, withhold_scene=True, restarts=3)
    assert again.info["restarts"][1]["start"].endswith("away")


def test_the_command_line_takes_a_scene(tmp_path, capsys):
    path = Scene((Obstacle.sphere(0.03, [0.3, 0.0, 0.2], name="ball"),)).save(tmp_path / "s.json")
    target = [str(v) for v in paper.TABLE3_TARGET_M]
    code = main(["solve", "--target", *target, "--scene", str(path), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["converged"] and "'ball'" in data["closest_pair"]
    assert data["closest_distance_m"] >= MODEL.safety_m
    code = main(["solve", "--target", *target, "--scene", str(path)])
    assert "closest pair:" in capsys.readouterr().out
    (tmp_path / "bad.json").write_text('{"obstacles": [{"kind": "box", "name": "shelf"}]}')
    assert main(["solve", "--target", *target, "--scene", str(tmp_path / "bad.json")]) == 2
    assert "'shelf'" in capsys.readouterr().err
    assert main(["solve", "--target", *target, "--withhold-scene"]) == 2
    assert "--withhold-scene needs --scene" in capsys.readouterr().err


def test_the_solvers_rows_are_coals_distances_and_their_gradients(robot):
    """The rows dls-qp (and sqp) take from the distance core are the judge's distances of
    the pairs within the activation distance, and their gradients its first-order change."""
    q = random_configurations(robot, 1, 4)[0]
    P = robot.points_geometric(q)
    clearance = Clearance(
        [
            Obstacle.sphere(0.05, P[3] + [0.1, 0.05, 0.0]),
            Obstacle.box([0.1] * 3, P[5] + [0.12, -0.1, 0.05]),
        ]
    )
    pairs, d, G, _ = clearance.core(robot).near(q, 0.5)
    D0 = clearance.values(State(robot, q))[0]
    near = np.argwhere(D0 < 0.5)
    np.testing.assert_array_equal(pairs, near)
    coal_d = D0[near[:, 0], near[:, 1]]
    shallow = coal_d > -0.01  # coal's depth of a deeper overlap is not exact (test_distance)
    np.testing.assert_allclose(d[shallow], coal_d[shallow], atol=1e-9)
    assert len(d) > 20 and shallow.sum() < len(d)
    dq = np.random.default_rng(0).normal(size=robot.nq) * 1e-6
    moved = clearance.values(State(robot, q + dq))[0][near[:, 0], near[:, 1]] - coal_d
    # first order, to the finite difference's own accuracy (coal's GJK to 1e-10 m)
    np.testing.assert_allclose(
        (G @ dq)[shallow], moved[shallow], atol=2e-3 * np.abs(moved[shallow]).max()
    )


def test_fabrik_plus_keeps_the_scene_and_its_free_space_bits(robot):
    # seed 3: the obstacle-aware FABRIK gets round the ball alone, and fabrik-plus keeps
    # its answer; seed 4: it stalls, and the finish (dls-qp, which keeps the clearance) ends
    for seed, stages in ((3, ["fabrik"]), (4, ["fabrik", "dls-qp"])):
        q_w, scene = _witness_scene(robot, seed)
        target = Target(robot.end_position(q_w))
        fabrik = solve(robot, target, solver="fabrik", scene=scene, tol=1e-4)
        plus = solve(robot, target, solver="fabrik-plus", scene=scene, tol=1e-4)
        assert fabrik.converged is (len(stages) == 1) and plus.converged, seed
        assert [s["stage"] for s in plus.info["stages"]] == stages
        assert robot.check(plus.q, scene).closest[1] >= MODEL.safety_m - 1e-12
        if len(stages) == 1:
            np.testing.assert_array_equal(plus.q, fabrik.q)


def test_what_a_solver_cannot_take_is_refused(robot):
    q_w, scene = _witness_scene(robot)
    target = Target(robot.end_position(q_w))
    with pytest.raises(InputError, match="qp_solver='daqp'"):
        solve(robot, target, solver="dls-qp", scene=scene, qp_solver="casadi-daqp")
    with pytest.raises(InputError, match="margin objective"):
        solve(robot, target, solver="ipopt", scene=scene, objective="margin")
    # eight plates, which the sampled rows of old made too many NLP rows for: taken by all
    plates = Scene(tuple(Obstacle.box([0.3, 0.3, 0.02], [0, 0, 0.1 * (i + 1)]) for i in range(8)))
    for solver in ("dls-qp", "sqp", "ipopt"):
        taken = solve(robot, target, solver=solver, scene=plates, max_iter=50)
        closest = robot.check(taken.q, plates).closest
        assert "obstacle 'box" in closest[0]
        assert not taken.converged or closest[1] >= MODEL.safety_m


def test_a_robot_with_more_limits_shares_its_geometry(robot):
    arrays = robot.arrays
    scene = Scene((Obstacle.sphere(0.05, [0.3, 0, 0.5]),))
    judged = with_scene(robot, scene)
    assert judged.arrays is arrays and judged.limits[-1].kind == "collision"
    assert with_scene(robot, scene) is judged  # made once per scene object
    assert with_scene(robot, Scene(scene.obstacles)) is not judged


def test_a_robot_keeps_the_recent_scenes_only():
    from hretr_bench.collision import SCENES_KEPT  # noqa: PLC0415

    robot = Robot.paper()  # its own: the memo is the robot's
    first = Scene((Obstacle.sphere(0.05, [0.3, 0, 0.5]),))
    judged = with_scene(robot, first)
    for i in range(SCENES_KEPT - 1):  # the first scene the oldest but kept
        with_scene(robot, Scene((Obstacle.sphere(0.05, [0.3, 0.01 * i, 0.5]),)))
    assert with_scene(robot, first) is judged  # now the most recent
    for i in range(SCENES_KEPT):  # the first scene pushed out
        with_scene(robot, Scene((Obstacle.sphere(0.05, [0.3, 0.01 * i, 0.6]),)))
    kept = robot.memo(("scene", "kept"), dict)
    assert len(kept) == SCENES_KEPT and id(first) not in kept
    again = with_scene(robot, first)  # made again: another robot, the same verdicts
    assert again is not judged
    q = np.full(robot.nq, 0.1)
    assert again.check(q).closest == judged.check(q).closest


def test_a_pair_measured_again_gives_coals_distance(robot):
    # the fallback for a pair whose EPA failed: coal's own defaults, the same distance here
    clearance = Clearance([Obstacle.box([0.2, 0.2, 0.2], [0, 0, 0.5])])
    D = clearance.values(State(robot, robot.q_home()))[0]
    assert D[11, 0] == pytest.approx(-0.1 - MODEL.link_radius_m, abs=1e-9)  # link 3 inside
    assert clearance.world(robot)._again(11, 0) == pytest.approx(D[11, 0], abs=1e-6)


def test_a_target_inside_an_obstacle_gets_an_honest_status(robot):
    target = Target(paper.TABLE3_TARGET_M)
    ball = Scene((Obstacle.sphere(0.08, paper.TABLE3_TARGET_M, name="ball"),))
    for solver in ("fabrik", "dls-qp", "fabrik-plus"):
        result = solve(robot, target, solver=solver, scene=ball, restarts=2)
        assert not result.converged, solver  # the tip cannot be there and clear of the ball
        assert result.status.value in ("infeasible", "stalled", "max_iterations"), solver
        where, distance = result.constraints.closest
        assert "'ball'" in where and (distance < MODEL.safety_m or not result.reached)
