"""The robot's collision model and the clearance limit: how far the trunk's bodies are from
the obstacles of a scene, by coal through Pinocchio.

**The bodies** (:func:`bodies`), base to tip:

* ``platform k`` (k = 0..n): a cylinder of the platform's printed radius (the larger of the
  module's ``r_moving_m`` and the next module's ``r_base_m``; ``r_base_m`` of module 1 for
  the base platform) and of thickness ``platform_thickness_m``, centred on the platform
  centre P_k with its axis along the platform normal;
* ``link k`` (k = 1..n): module k's central link, a capsule of radius ``link_radius_m``
  from P_(k-1) to P_k;
* ``module k leg i``: a capsule of radius ``leg_radius_m`` between the leg's attachment
  points b_i and a_i (Eq. 4), in the robot's leg-frame model.

The radii, the thickness and the safety distance are ours (:class:`CollisionModel`, the
defaults of ``docs/obstacles.md``); the paper prints the platform radii only. Self-collision
is not checked: the bodies of one module touch by construction, and the bend cone keeps
distant modules apart (``docs/obstacles.md`` has what was measured).

The links and platforms are rigid bodies of the Pinocchio chain (a ``pinocchio.
GeometryModel`` on the robot's joints); a leg is not (it slides and turns between two
bodies), so its capsule hangs on the world frame and is placed and sized for each
configuration. The obstacles are fixed geometry of the same model, and
``pinocchio.computeDistances`` gives every (body, obstacle) pair's signed distance:
negative where they overlap (penetration).

**The clearance** (:class:`Clearance`) is a :class:`~hretr_bench.limits.Limit` of kind
``collision``: its margin is each pair's distance less the safety distance. A robot that
holds it (``robot.with_limits(Clearance(scene))``; ``solve(..., scene=)`` does this) has
every answer judged by it: one that reaches the target but collides is ``infeasible``, the
violation naming the pair.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from hretr_bench import geometry as geo
from hretr_bench import urdf
from hretr_bench.limits import Limit, Row, State
from hretr_bench.scene import Obstacle, Scene, as_scene
from hretr_bench.validation import InputError, as_non_negative, as_positive

# coal's GJK and EPA tolerance [m] for the pairs that are not closed-form (a box, a
# cylinder): its default, 1e-6, leaves distances a micrometre out.
GJK_TOLERANCE = 1e-10
# How far below the safety distance [m] coal's distance may be and the clearance still hold:
# its round-off at GJK_TOLERANCE, so that no verdict at the safety distance is the
# round-off's. The solvers aim CLEARANCE_AIM_M beyond the safety distance, so that their
# answers are clear by coal's measure to spare.
CLEARANCE_TOL_M = 1e-9
CLEARANCE_AIM_M = 1e-6
# A distance below this [m] is no distance of this robot's bodies: coal's EPA failed.
_FAILED_M = 1e3


def _settle_coal() -> None:
    """One distance between every pair of the primitives used here, at import: coal's
    first distance of a kind of pair sets up state that later ones read (a duct's dls-qp
    run took 433 steps in a fresh process and 424 after one box-capsule distance), so that
    the judge's distances depend on nothing a process did before."""
    request = coal.DistanceRequest()
    request.gjk_tolerance = request.epa_tolerance = GJK_TOLERANCE
    shapes = [coal.Sphere(0.1), coal.Capsule(0.1, 0.2), coal.Box(0.2, 0.2, 0.2),
              coal.Cylinder(0.1, 0.2), coal.Halfspace(np.array([0.0, 0.0, 1.0]), -1.0)]  # fmt: skip
    apart = coal.Transform3s(np.eye(3), np.array([0.5, 0.1, 0.2]))
    for a in shapes[:4]:
        for b in shapes:
            coal.distance(a, coal.Transform3s(), b, apart, request, coal.DistanceResult())


@dataclass(frozen=True)
class CollisionModel:
    """The robot's shapes and the clearance it keeps (ours: the paper prints none of them
    but the platform radii).

    Attributes:
        link_radius_m: Radius of each central link's capsule [m].
        leg_radius_m: Radius of each leg's capsule [m].
        platform_thickness_m: Thickness of each platform's cylinder [m].
        safety_m: The clearance every body keeps from every obstacle [m]: the limit's
            margin is the distance less this.
    """

    link_radius_m: float = 0.02
    leg_radius_m: float = 0.008
    platform_thickness_m: float = 0.01
    safety_m: float = 0.005

    def __post_init__(self) -> None:
        for name in ("link_radius_m", "leg_radius_m", "platform_thickness_m"):
            object.__setattr__(self, name, as_positive(name, getattr(self, name)))
        object.__setattr__(self, "safety_m", as_non_negative("safety_m", self.safety_m))


@dataclass(frozen=True)
class Body:
    """One of the robot's collision bodies.

    Attributes:
        name: ``platform k``, ``link k`` or ``module k leg i`` (1-based, as the paper).
        kind: ``platform``, ``link`` or ``leg``.
        module: The module it belongs to (1-based; None for the base platform).
        leg: The leg (1-based) for a leg, else None.
        radius: Its radius [m] (a platform's printed radius).
    """

    name: str
    kind: str
    module: int | None
    leg: int | None
    radius: float


def body_of_index(b: int) -> tuple[str, int | None, int | None]:
    """The name, module and leg (1-based) of body ``b`` of :func:`bodies`: platform 0, then
    five a module (its link, three legs, its platform)."""
    if b == 0:
        return "platform 0", None, None
    k, j = divmod(b - 1, 5)
    k += 1
    if j == 0:
        return f"link {k}", k, None
    if j == 4:
        return f"platform {k}", k, None
    return f"module {k} leg {j}", k, j


def platform_radii(robot) -> np.ndarray:
    """Each platform's radius [m], (n+1,): the base's ``r_base_m``, then the larger of a
    module's ``r_moving_m`` and the next one's ``r_base_m``, the end's ``r_moving_m``
    (:func:`hretr_bench.urdf.platform_radii`, which the URDF's platforms are)."""
    return np.array(urdf.platform_radii(robot.modules))


def bodies(robot, model: CollisionModel = CollisionModel()) -> tuple[Body, ...]:
    """The robot's collision bodies, base to tip: ``platform 0``, then for each module its
    link, its three legs and its moving platform."""
    radii = platform_radii(robot)
    out = [Body("platform 0", "platform", None, None, float(radii[0]))]
    for k in range(1, robot.n_modules + 1):
        out.append(Body(f"link {k}", "link", k, None, model.link_radius_m))
        out += [Body(f"module {k} leg {i}", "leg", k, i, model.leg_radius_m) for i in (1, 2, 3)]
        out.append(Body(f"platform {k}", "platform", k, None, float(radii[k])))
    return tuple(out)


def obstacle_shape(obstacle: Obstacle):
    """The obstacle as a coal shape and its placement (a ``pinocchio.SE3``)."""
    kind, size = obstacle.kind, obstacle.size
    if kind == "halfspace":
        return coal.Halfspace(np.array(obstacle.normal), obstacle.offset), pin.SE3.Identity()
    placement = pin.SE3(np.array(obstacle.rotation), np.array(obstacle.position))
    if kind == "sphere":
        return coal.Sphere(size[0]), placement
    if kind == "capsule":
        return coal.Capsule(size[0], size[1]), placement
    if kind == "cylinder":
        return coal.Cylinder(size[0], size[1]), placement
    return coal.Box(*size), placement


class CollisionWorld:
    """A robot's bodies and a scene's obstacles in one ``pinocchio.GeometryModel``, with every
    (body, obstacle) pair: what :class:`Clearance` measures with.

    Attributes:
        robot, scene, model: What it is built of.
        bodies: The robot's :class:`Body` list (:func:`bodies`).
        geometry: The ``pinocchio.GeometryModel``: the bodies first, then the obstacles.
        data: Its ``pinocchio.GeometryData``.
    """

    def __init__(self, robot, scene: Scene, model: CollisionModel) -> None:
        self.robot, self.scene, self.model = robot, scene, model
        self.bodies = bodies(robot, model)
        self.geometry = pin.GeometryModel()
        self._legs: list[tuple[int, int, int]] = []  # (geometry id, module 0-based, leg 0-based)
        for body in self.bodies:
            self._add_body(body)
        self._obstacles = []
        for obstacle in scene:
            shape, placement = obstacle_shape(obstacle)
            thing = pin.GeometryObject(obstacle.name, 0, placement, shape)
            self._obstacles.append(self.geometry.addGeometryObject(thing))
        for b in range(len(self.bodies)):
            for o in self._obstacles:
                self.geometry.addCollisionPair(pin.CollisionPair(b, o))
        self.data = pin.GeometryData(self.geometry)
        for request in self.data.distanceRequests:  # GJK and EPA to 1e-10 m (1e-6 default)
            request.gjk_tolerance = request.epa_tolerance = GJK_TOLERANCE
            request.gjk_max_iterations = request.epa_max_iterations = 1000
        self._pin_data = robot.model.createData()
        self._last = None  # (q, its distances): the configuration data now holds

    def _add_body(self, body: Body) -> None:
        robot, model = self.robot, self.model
        if body.kind == "leg":
            shape, joint, placement = coal.Capsule(model.leg_radius_m, 1.0), 0, pin.SE3.Identity()
        elif body.kind == "link":
            d = float(robot.link_lengths_m[body.module - 1])
            shape = coal.Capsule(model.link_radius_m, d)
            joint = 2 * (body.module - 1)  # fixed to the frame below it (the world for link 1)
            placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5 * d]))
        else:
            shape = coal.Cylinder(body.radius, model.platform_thickness_m)
            joint = 0 if body.module is None else 2 * body.module  # module k's moving frame
            placement = pin.SE3.Identity()
        gid = self.geometry.addGeometryObject(
            pin.GeometryObject(body.name, joint, placement, shape)
        )
        if body.kind == "leg":
            self._legs.append((gid, body.module - 1, body.leg - 1))

    def distances(self, state: State) -> np.ndarray:
        """Every (body, obstacle) pair's signed distance [m] in each of ``state``'s
        configurations, (N, bodies, obstacles)."""
        n_b, n_o = len(self.bodies), len(self._obstacles)
        if len(state) == 1 and self._last is not None and np.array_equal(state.Q, self._last[0]):
            return self._last[1].copy()  # the configuration just measured (data holds it)
        out = np.empty((len(state), n_b, n_o))
        if not n_o:
            return out
        b, a = state.leg_points
        geometry, data, robot = self.geometry, self.data, self.robot
        shapes = [geometry.geometryObjects[gid].geometry for gid, _, _ in self._legs]
        for j, q in enumerate(state.Q):
            pin.updateGeometryPlacements(robot.model, self._pin_data, geometry, data, q)
            for shape, (gid, k, i) in zip(shapes, self._legs, strict=True):
                axis = a[j, k, i] - b[j, k, i]
                length = math.sqrt(geo.dot3(axis, axis))
                shape.halfLength = 0.5 * length
                frame = geo.normal_frames(axis / length)
                data.oMg[gid] = pin.SE3(frame, 0.5 * (a[j, k, i] + b[j, k, i]))
            pin.computeDistances(geometry, data)
            results = data.distanceResults
            out[j] = np.array([r.min_distance for r in results]).reshape(n_b, n_o)
            for body, o in np.argwhere(~(out[j] > -_FAILED_M)):
                out[j, body, o] = self._again(int(body), int(o))
        self._last = (state.Q[-1:].copy(), out[-1:].copy())
        return out

    def _again(self, b: int, o: int) -> float:
        """A pair whose EPA failed (coal then reports -DBL_MAX: overlapping, depth unknown),
        measured again with coal's own default tolerances; -inf if it fails again."""
        geometry, data = self.geometry, self.data
        i, k = b, len(self.bodies) + o
        request, result = coal.DistanceRequest(), coal.DistanceResult()
        d = coal.distance(
            geometry.geometryObjects[i].geometry, _transform(data.oMg[i]),
            geometry.geometryObjects[k].geometry, _transform(data.oMg[k]),
            request, result,
        )  # fmt: skip
        return float(d) if d > -_FAILED_M else -math.inf


_settle_coal()


def _transform(placement):
    return coal.Transform3s(np.array(placement.rotation), np.array(placement.translation))


class Clearance(Limit):
    """Every body of the robot at least ``model.safety_m`` from every obstacle of ``scene``:
    the limit ``collision``, its margins (bodies, obstacles) the pairs' signed distances by
    coal less the safety distance [m]. It holds to :data:`CLEARANCE_TOL_M` (coal's
    round-off), and it is a limit of the world: every answer is judged by it, with
    ``constraints=False`` too.

    Args:
        scene: The obstacles (a :class:`~hretr_bench.scene.Scene`, a list of obstacles or a
            path to a scene file), not empty.
        model: The robot's shapes and the safety distance.
    """

    kind = "collision"
    unit = "m"
    tolerance = CLEARANCE_TOL_M  # coal's round-off
    world_limit = True  # judged with constraints=False too: a scene is not a mechanical limit

    def __init__(self, scene, model: CollisionModel | None = None) -> None:
        scene = as_scene(scene)
        if scene is None:
            raise InputError("a clearance needs a scene with at least one obstacle")
        if model is not None and not isinstance(model, CollisionModel):
            raise InputError(f"model must be a CollisionModel, got {type(model).__name__}")
        self.scene, self.model = scene, model or CollisionModel()
        self._worlds: dict = {}

    def __repr__(self) -> str:
        return f"Clearance({len(self.scene)} obstacles, safety {self.model.safety_m} m)"

    def world(self, robot) -> CollisionWorld:
        """The robot's :class:`CollisionWorld` with this scene (built once per robot)."""
        key = (robot.modules, robot.leg_frames)
        if key not in self._worlds:
            self._worlds[key] = CollisionWorld(robot, self.scene, self.model)
        return self._worlds[key]

    def core(self, robot):
        """The robot's :class:`hretr_bench.distance.SceneCore` with this scene: the
        solvers' exact compiled distances (built once per robot; coal stays the judge)."""
        from hretr_bench.distance import SceneCore  # noqa: PLC0415 - numba on first use

        key = ("core", robot.modules, robot.leg_frames)
        if key not in self._worlds:
            self._worlds[key] = SceneCore(robot, self.scene, self.model)
        return self._worlds[key]

    def shape(self, robot) -> tuple[int, ...]:
        return (1 + 5 * robot.n_modules, len(self.scene))

    def values(self, state: State) -> np.ndarray:
        """Each pair's signed distance [m] (negative: penetration)."""
        return self.world(state.robot).distances(state)

    def margins(self, state: State) -> np.ndarray:
        return self.values(state) - self.model.safety_m

    def bounds(self, state: State) -> np.ndarray:
        return np.full((len(state), *self.shape(state.robot)), self.model.safety_m)

    def scales(self, robot) -> np.ndarray:
        """A clearance is normalised by the link radius: a margin of one link radius is 1."""
        return np.full(self.shape(robot), self.model.link_radius_m)

    def place(self, index: tuple[int, ...]) -> tuple[int | None, int | None]:
        body = body_of_index(index[0])
        return body[1], body[2]

    def detail(self, index: tuple[int, ...]) -> str | None:
        return f"{body_of_index(index[0])[0]} and obstacle {self.scene.names[index[1]]!r}"

    def rows(self, chain, slack=None) -> list[Row]:
        """Not expressions: the NLP solvers take a scene's clearance as the distance core's
        rows (``hretr_bench.solvers._nlp.ClearanceRows``, exact, one a pair, the scene as
        parameters), built beside the NLP of the robot without it (:func:`split_clearance`)."""
        raise InputError(
            "a scene's clearance enters an NLP as the distance core's rows (ClearanceRows), "
            "not as CasADi expressions: build the NLP of split_clearance(robot)[0]"
        )


# The robots holding a scene that a robot keeps (with_scene), the most recently used: a
# loop over many scenes (an experiment's, a scene builder's trials) holds no more than these.
SCENES_KEPT = 16
_SCENES_LOCK = threading.Lock()


def with_scene(robot, scene):
    """``robot`` holding the clearance from ``scene`` (a :class:`Scene`, a list of
    obstacles, a path to a scene file, or a :class:`Clearance` with its own model), made
    once per scene object and kept on the robot (the :data:`SCENES_KEPT` most recently
    used: another is made again, the same); ``robot`` itself for no scene or an empty one,
    so that an empty scene changes nothing."""
    if scene is None:
        return robot
    if not isinstance(scene, Clearance):
        scene = as_scene(scene)
        if scene is None:
            return robot
    kept = robot.memo(("scene", "kept"), OrderedDict)  # id(scene) -> (robot, scene)
    key = id(scene)  # the scene kept alive with its entry: its id is not reused meanwhile
    with _SCENES_LOCK:
        entry = kept.get(key)
        if entry is not None:
            kept.move_to_end(key)
            return entry[0]
    clearance = scene if isinstance(scene, Clearance) else Clearance(scene)
    judged = robot.with_limits(clearance)
    judged.memo(("scene", "free"), lambda: robot)  # what split_clearance returns
    with _SCENES_LOCK:
        entry = kept.setdefault(key, (judged, scene))  # another thread's, if it was first
        kept.move_to_end(key)
        while len(kept) > SCENES_KEPT:
            kept.popitem(last=False)
    return entry[0]


def split_clearance(robot):
    """(the robot without its scene's clearance, the clearance), or (robot, None) without
    one: the robot whose NLP rows a solver builds once for every scene (``dls-qp``, ``sqp``
    and ``ipopt``, whose clearance rows come from the distance core)."""
    clearance = clearance_of(robot)
    if clearance is None:
        return robot, None

    def build():
        others = tuple(lim for lim in robot.added_limits if lim is not clearance)
        return type(robot)(robot.modules, leg_frames=robot.leg_frames, limits=others)

    return robot.memo(("scene", "free"), build), clearance


def clearance_of(robot) -> Clearance | None:
    """The clearance a robot holds (:func:`with_scene`), or None."""
    return next((lim for lim in robot.added_limits if isinstance(lim, Clearance)), None)
