import coal
import numpy as np
import pinocchio as pin
import pytest

from hretr_bench import Robot
from hretr_bench.collision import CollisionModel, CollisionWorld, body_of_index
from hretr_bench.limits import State
from hretr_bench.scene import Obstacle, Scene


@pytest.mark.parametrize("robot_", [Robot.paper(), Robot.uniform(9)], ids=["paper", "uniform9"])
def test_urdf_loads_back_with_the_same_fk(robot_, tmp_path, rng):
    path = robot_.to_urdf(tmp_path / "hretr.urdf")
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    assert model.nq == robot_.nq
    names = [model.names[j] for j in range(1, model.njoints)]
    assert names == [f"module{k // 2 + 1}_{'yx'[k % 2]}" for k in range(robot_.nq)]
    end = model.getFrameId("end")
    np.testing.assert_allclose(model.upperPositionLimit, robot_.theta_max_rad.repeat(2))
    for _ in range(10):
        q = rng.uniform(-0.7, 0.7, robot_.nq)
        pin.framesForwardKinematics(model, data, q)
        points, normal = robot_.forward(q)
        np.testing.assert_allclose(data.oMf[end].translation, points[-1], atol=1e-12)
        np.testing.assert_allclose(data.oMf[end].rotation[:, 2], normal, atol=1e-12)


def test_the_urdf_carries_the_collision_models_rigid_bodies(tmp_path, rng):
    # every link and platform of the collision model, as the URDF's <collision> elements
    # (a capsule as a cylinder and two spheres), is as far from a ball as the judge's body
    robot = Robot.paper()
    model = CollisionModel(link_radius_m=0.03, platform_thickness_m=0.02)
    path = robot.to_urdf(tmp_path / "hretr.urdf", collision=model)
    geometry = pin.buildGeomFromUrdf(robot.model, str(path), pin.GeometryType.COLLISION)
    owner = [g.name.rsplit("_", 1)[0] for g in geometry.geometryObjects]
    assert len(geometry.geometryObjects) == 7 + 6 * 3  # 7 platforms, 6 links of 3 parts
    data = geometry.createData()
    checked = 0
    for _ in range(5):
        q = rng.uniform(-0.5, 0.5, robot.nq)
        ball = Obstacle.sphere(0.04, rng.uniform([-0.5, -0.5, 0.2], [0.5, 0.5, 1.2]))
        world = CollisionWorld(robot, Scene((ball,)), model)
        judged = world.distances(State(robot, q[None]))[0, :, 0]
        pdata = robot.model.createData()
        pin.updateGeometryPlacements(robot.model, pdata, geometry, data, q)
        parts: dict[str, list[float]] = {}
        for g, name, placement in zip(geometry.geometryObjects, owner, data.oMg, strict=True):
            d = coal.distance(
                g.geometry, coal.Transform3s(placement.rotation, placement.translation),
                coal.Sphere(0.04), coal.Transform3s(np.eye(3), ball.position),
                coal.DistanceRequest(), coal.DistanceResult(),
            )  # fmt: skip
            parts.setdefault(name, []).append(d)
        # the URDF's links in order: base, module1, ..., module6; each body of the judge
        # that is rigid (a link or a platform) is there
        by_link = [parts[name] for name in dict.fromkeys(owner)]
        for b, distance in enumerate(judged):
            name, module, leg = body_of_index(b)
            if leg is not None or distance <= 0:
                continue
            frame = (module or 0) if name.startswith("platform") else module - 1
            expected = by_link[frame][0] if name.startswith("platform") else min(by_link[frame][1:])
            assert expected == pytest.approx(distance, abs=1e-6), name
            checked += 1
    assert checked >= 5 * 10
