import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from hretr_bench import Robot


def _bitwise(session):
    """tests/test_bitwise.py's module where the session runs it, else None."""
    return next(
        (item.module for item in session.items if item.path.name == "test_bitwise.py"), None
    )


def pytest_collection_finish(session):
    """Start tests/test_bitwise.py's child probes as soon as the session's tests are known
    (where they include it): their minutes of compiling for a generic CPU then overlap the
    tests that run before it, not the session's wall time."""
    module = _bitwise(session)
    if module is not None and not session.config.option.collectonly:
        tmp = Path(tempfile.mkdtemp(prefix="hretr-bitwise-"))
        module.STARTED.update(tmp=tmp, children=module.start_children(tmp))


def pytest_sessionfinish(session):
    """Stop the child probes if the session ends before test_bitwise took them, and remove
    their folder."""
    module = _bitwise(session)
    if module is None:
        return
    for child in module.STARTED.pop("children", {}).values():
        child.kill()
        child.communicate()
    if "tmp" in module.STARTED:
        shutil.rmtree(module.STARTED.pop("tmp"), ignore_errors=True)


@pytest.fixture(scope="session")
def robot() -> Robot:
    return Robot.paper()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20221)


@pytest.fixture(scope="session")
def paper_frames_robot() -> Robot:
    """The paper's robot with the paper's own leg frames (Table III's)."""
    return Robot.paper(leg_frames="paper")


@pytest.fixture(params=["chain", "paper"], ids=["chain-frames", "paper-frames"])
def any_robot(request, robot, paper_frames_robot) -> Robot:
    """The paper's robot under each leg-frame model, for tests that compare
    implementations: both must hold under both."""
    return robot if request.param == "chain" else paper_frames_robot
