"""Obstacles around the trunk: convex primitives with poses, built from Python or read from a
JSON file, every one validated and named.

An obstacle is one of

* ``sphere``: ``radius`` [m] about ``position``;
* ``capsule``: ``radius`` and ``length`` [m] (between its end-sphere centres) along its local
  z axis, centred at ``position``;
* ``box``: ``size`` [m], its full edge lengths (x, y, z) in its own frame, centred at
  ``position``;
* ``cylinder``: ``radius`` and ``length`` [m] along its local z axis, centred at
  ``position``;
* ``halfspace``: every point x with ``normal . x <= offset`` (``normal`` the unit normal of
  the free side, ``offset`` [m]); it has no pose.

A pose is ``position`` [m] (3,) and ``rotation`` (3, 3), a proper rotation of the obstacle's
frame in the world (the base frame of the robot); a file may give ``rpy`` [rad] instead, as
URDF does (``R = Rz(yaw) Ry(pitch) Rx(roll)``). Every obstacle has a name, unique in its
scene (``"<kind><i>"`` by default, i its index), and every error names it.

The file format (``Scene.from_file``, ``Scene.save``)::

    {"obstacles": [
        {"kind": "sphere", "name": "ball", "radius": 0.05, "position": [0.3, 0.1, 0.6]},
        {"kind": "box", "size": [0.4, 0.4, 0.02], "position": [0, 0, 0.5], "rpy": [0, 0, 0.3]},
        {"kind": "halfspace", "normal": [0, 0, 1], "offset": -0.05}
    ]}

The clearance between the robot and a scene is a limit (:class:`hretr_bench.collision.
Clearance`); an empty scene is no limit at all.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from hretr_bench.validation import InputError

KINDS = ("sphere", "capsule", "box", "cylinder", "halfspace")
# what each kind is sized by, in the file and in Obstacle.size
SIZES = {
    "sphere": ("radius",),
    "capsule": ("radius", "length"),
    "box": ("size",),
    "cylinder": ("radius", "length"),
    "halfspace": (),
}
_ROTATION_TOL = 1e-9


def rpy_rotation(rpy) -> np.ndarray:
    """URDF's roll-pitch-yaw [rad] as a rotation: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _numbers(where: str, name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    if isinstance(value, (str, bytes, bool)) or value is None:
        raise InputError(f"{where}: {name} must be numbers of shape {shape}, got {value!r}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"{where}: {name} must be numbers of shape {shape}, got {value!r}"
        ) from None
    if arr.shape != shape:
        raise InputError(f"{where}: {name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{where}: {name} contains NaN or inf")
    return arr


@dataclass(frozen=True)
class Obstacle:
    """One convex obstacle (see the module's docstring for the kinds).

    Attributes:
        kind: ``sphere``, ``capsule``, ``box``, ``cylinder`` or ``halfspace``.
        size: Its sizes [m] in the order of :data:`SIZES` (radius; radius, length; the box's
            three edge lengths; nothing for a half-space), each > 0.
        position: Its centre [m] (3,); for a half-space, the unit normal of its free side.
        rotation: Its frame in the world (3, 3), a proper rotation; for a half-space, the
            identity.
        offset: A half-space's offset [m] (``normal . x <= offset`` is inside); 0 otherwise.
        name: Its name, as errors and collisions report it.
    """

    kind: str
    size: tuple[float, ...] | list = ()
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    offset: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        where = f"obstacle {self.name!r}" if self.name else "obstacle"
        if self.kind not in KINDS:
            raise InputError(f"{where}: unknown kind {self.kind!r}; known: {', '.join(KINDS)}")
        where = f"{self.kind} {self.name!r}" if self.name else self.kind
        wanted = 3 if self.kind == "box" else len(SIZES[self.kind])
        size = _numbers(where, "size", self.size, (wanted,))
        if np.any(size <= 0):
            raise InputError(f"{where}: every size must be > 0, got {size.tolist()}")
        position = _numbers(where, "position", self.position, (3,))
        rotation = _numbers(where, "rotation", self.rotation, (3, 3))
        if (
            np.abs(rotation.T @ rotation - np.eye(3)).max() > _ROTATION_TOL
            or np.linalg.det(rotation) < 0
        ):
            raise InputError(f"{where}: rotation must be a proper rotation (orthonormal, det +1)")
        offset = float(_numbers(where, "offset", self.offset, ()))
        if self.kind == "halfspace":
            norm = float(np.hypot(np.hypot(position[0], position[1]), position[2]))
            if norm < 1e-12:
                raise InputError(f"{where}: normal must be non-zero")
            position = position / norm
        elif offset != 0.0:
            raise InputError(f"{where}: only a half-space has an offset")
        position.setflags(write=False)
        rotation.setflags(write=False)
        object.__setattr__(self, "size", tuple(float(s) for s in size))
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(self, "offset", offset)

    # -- the kinds, by keyword
    @classmethod
    def sphere(cls, radius, position, *, name: str = "") -> Obstacle:
        return cls("sphere", (radius,), position, name=name)

    @classmethod
    def capsule(cls, radius, length, position, rotation=None, *, name: str = "") -> Obstacle:
        return cls("capsule", (radius, length), position, _rotation(rotation), name=name)

    @classmethod
    def box(cls, size, position, rotation=None, *, name: str = "") -> Obstacle:
        return cls("box", size, position, _rotation(rotation), name=name)

    @classmethod
    def cylinder(cls, radius, length, position, rotation=None, *, name: str = "") -> Obstacle:
        return cls("cylinder", (radius, length), position, _rotation(rotation), name=name)

    @classmethod
    def halfspace(cls, normal, offset, *, name: str = "") -> Obstacle:
        return cls("halfspace", (), normal, offset=offset, name=name)

    @property
    def normal(self) -> np.ndarray:
        """A half-space's unit normal (its free side)."""
        return self.position

    def as_dict(self) -> dict:
        """The obstacle as its file entry."""
        out: dict = {"kind": self.kind, "name": self.name}
        if self.kind == "halfspace":
            out.update(normal=self.position.tolist(), offset=self.offset)
            return out
        if self.kind == "box":
            out["size"] = list(self.size)
        else:
            out.update(zip(SIZES[self.kind], self.size, strict=True))
        out["position"] = self.position.tolist()
        if not np.array_equal(self.rotation, np.eye(3)):
            out["rotation"] = self.rotation.tolist()
        return out

    @classmethod
    def from_dict(cls, entry: dict, index: int = 0) -> Obstacle:
        """An obstacle from its file entry (``index``, its place in the file, names it when
        the entry does not)."""
        if not isinstance(entry, dict):
            raise InputError(f"obstacle {index}: must be an object, got {entry!r}")
        entry = dict(entry)
        kind = entry.pop("kind", None)
        name = entry.pop("name", None) or f"{kind}{index}"
        if not isinstance(name, str):
            raise InputError(f"obstacle {index}: name must be a string, got {name!r}")
        where = f"obstacle {name!r}"
        if kind not in KINDS:
            raise InputError(f"{where}: unknown kind {kind!r}; known: {', '.join(KINDS)}")
        if kind == "halfspace":
            for key in ("normal", "offset"):
                if key not in entry:
                    raise InputError(f"{where}: a halfspace needs {key!r}")
            normal, offset = entry.pop("normal"), entry.pop("offset")
            _refuse_left(where, entry)
            return cls("halfspace", (), normal, offset=offset, name=name)
        sizes = []
        for key in SIZES[kind]:
            if key not in entry:
                raise InputError(f"{where}: a {kind} needs {key!r}")
            sizes.append(entry.pop(key))
        size = sizes[0] if kind == "box" else tuple(sizes)
        if "position" not in entry:
            raise InputError(f"{where}: a {kind} needs 'position'")
        position = entry.pop("position")
        if "rpy" in entry and "rotation" in entry:
            raise InputError(f"{where}: give rpy or rotation, not both")
        if "rpy" in entry:
            rotation = rpy_rotation(_numbers(where, "rpy", entry.pop("rpy"), (3,)))
        else:
            rotation = entry.pop("rotation", np.eye(3))
        _refuse_left(where, entry)
        return cls(kind, size, position, rotation, name=name)


def _rotation(rotation) -> np.ndarray:
    return np.eye(3) if rotation is None else rotation


def _refuse_left(where: str, entry: dict) -> None:
    if entry:
        raise InputError(f"{where}: unknown field(s) {', '.join(map(repr, sorted(entry)))}")


@dataclass(frozen=True)
class Scene:
    """The obstacles around the robot, in the robot's base frame.

    Attributes:
        obstacles: The obstacles; each gets a name (``"<kind><i>"``) where it has none,
            and the names must be unique.
    """

    obstacles: tuple[Obstacle, ...] = ()

    def __post_init__(self) -> None:
        named = []
        for i, given in enumerate(self.obstacles):
            if not isinstance(given, Obstacle):
                kind = type(given).__name__
                raise InputError(f"obstacle {i}: must be an Obstacle, got {kind}")
            named.append(given if given.name else replace(given, name=f"{given.kind}{i}"))
        seen, repeated = set(), set()
        for o in named:  # linear in the obstacles: a scene may hold many
            (repeated if o.name in seen else seen).add(o.name)
        repeated = sorted(repeated)
        if repeated:
            raise InputError(f"obstacle names must be unique: {', '.join(map(repr, repeated))}")
        object.__setattr__(self, "obstacles", tuple(named))

    def __len__(self) -> int:
        return len(self.obstacles)

    def __iter__(self):
        return iter(self.obstacles)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.obstacles)

    def as_dict(self) -> dict:
        return {"obstacles": [o.as_dict() for o in self.obstacles]}

    @classmethod
    def from_dict(cls, data: dict) -> Scene:
        """A scene from its file's content: ``{"obstacles": [entry, ...]}``."""
        if not isinstance(data, dict) or "obstacles" not in data:
            raise InputError('a scene must be an object with a list "obstacles"')
        entries = data["obstacles"]
        if not isinstance(entries, list):
            raise InputError(f'"obstacles" must be a list, got {type(entries).__name__}')
        left = set(data) - {"obstacles"}
        if left:
            raise InputError(f"a scene has unknown field(s) {', '.join(map(repr, sorted(left)))}")
        return cls(tuple(Obstacle.from_dict(e, i) for i, e in enumerate(entries)))

    @classmethod
    def from_file(cls, path) -> Scene:
        """A scene read from a JSON file (the format of the module's docstring)."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as error:
            raise InputError(f"cannot read scene {str(path)!r}: {error.strerror}") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise InputError(f"scene {str(path)!r} is not JSON: {error}") from None
        return cls.from_dict(data)

    def save(self, path) -> Path:
        """The scene written as JSON (read back by :meth:`from_file`)."""
        path = Path(path)
        path.write_text(json.dumps(self.as_dict(), indent=2) + "\n")
        return path


def as_scene(scene) -> Scene | None:
    """``scene`` as a :class:`Scene` (a path is read, a list of obstacles wrapped), or None
    for no scene; an empty scene is None too, so that it changes nothing."""
    if scene is None:
        return None
    if isinstance(scene, (str, Path)):
        scene = Scene.from_file(scene)
    elif isinstance(scene, (list, tuple)):
        scene = Scene(tuple(scene))
    elif not isinstance(scene, Scene):
        raise InputError(
            f"scene must be a Scene, a list of obstacles or a path, got {type(scene).__name__}"
        )
    return scene if len(scene) else None
