import numpy as np
import pinocchio as pin
import pytest

from hretr_bench import Robot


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
