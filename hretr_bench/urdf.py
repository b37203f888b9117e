"""URDF export of the trunk's serial chain (two revolute joints per module), with the
collision model's rigid bodies as ``<collision>`` elements."""

from __future__ import annotations


def platform_radii(modules) -> list[float]:
    """Each platform's radius [m], n+1 of them: the base's ``r_base_m``, then the larger of
    a module's ``r_moving_m`` and the next one's ``r_base_m``, the end's ``r_moving_m``."""
    radii = [modules[0].r_base_m]
    for k, m in enumerate(modules):
        above = modules[k + 1].r_base_m if k + 1 < len(modules) else 0.0
        radii.append(max(m.r_moving_m, above))
    return radii


def _collision(xyz: str, geometry: str) -> list[str]:
    return [
        "    <collision>",
        f'      <origin xyz="{xyz}" rpy="0 0 0"/>',
        f"      <geometry>{geometry}</geometry>",
        "    </collision>",
    ]


def _link(name: str, collisions: list[str]) -> list[str]:
    if not collisions:
        return [f'  <link name="{name}"/>']
    return [f'  <link name="{name}">', *collisions, "  </link>"]


def _bodies(radius: float, thickness: float, link_length: float | None, link_r: float):
    """The collision elements of a link frame: its platform (a cylinder of ``radius`` and
    ``thickness`` about its origin) and, above it, the next central link (a capsule of
    radius ``link_r`` and length ``link_length`` along z: a cylinder and its two end
    spheres, URDF having no capsule); no link for None."""
    out = _collision("0 0 0", f'<cylinder radius="{radius!r}" length="{thickness!r}"/>')
    if link_length is not None:
        half = 0.5 * link_length
        out += _collision(
            f"0 0 {half!r}", f'<cylinder radius="{link_r!r}" length="{link_length!r}"/>'
        )
        for z in (0.0, link_length):
            out += _collision(f"0 0 {z!r}", f'<sphere radius="{link_r!r}"/>')
    return out


def urdf_string(modules, collision=None) -> str:
    """The chain of ``modules`` (base to tip) as URDF text: the one description of the chain,
    from which :class:`~hretr_bench.robot.Robot` builds its Pinocchio model.

    Module k contributes the links ``module<k>_cross`` (the U joint's cross) and
    ``module<k>`` (its moving platform), the revolute joints ``module<k>_y`` (axis y, at
    the top of the central link, turned by the module twist about z) and ``module<k>_x``
    (axis x). A fixed joint carries the link ``end`` at the last centre, its z axis the
    end normal. The order of the revolute joints is the order of ``q``.

    With ``collision`` (a :class:`~hretr_bench.collision.CollisionModel`), the rigid bodies
    of the collision model are ``<collision>`` elements: ``base`` and each ``module<k>``
    carry their platform (a cylinder of the platform's printed radius and the model's
    thickness, about the platform centre) and the central link above it (a cylinder with a
    sphere at each end: the capsule from P_k to P_(k+1)). The legs slide and turn between
    two platforms, no rigid body of the chain: they are not in the URDF (the judge places
    them for each configuration, ``docs/obstacles.md``).
    """
    radii = platform_radii(modules)
    n = len(modules)

    def bodies(k: int) -> list[str]:  # platform k and link k+1
        if collision is None:
            return []
        length = modules[k].link_length_m if k < n else None
        return _bodies(radii[k], collision.platform_thickness_m, length, collision.link_radius_m)

    lines = ['<?xml version="1.0"?>', '<robot name="hretr">', *_link("base", bodies(0))]
    parent = "base"
    for k, m in enumerate(modules, start=1):
        lo, hi = -m.theta_max_rad, m.theta_max_rad
        for suffix, axis, child, xyz, yaw in (
            ("y", "0 1 0", f"module{k}_cross", f"0 0 {m.link_length_m!r}", m.twist_rad),
            ("x", "1 0 0", f"module{k}", "0 0 0", 0.0),
        ):
            lines += [
                *_link(child, bodies(k) if suffix == "x" else []),
                f'  <joint name="module{k}_{suffix}" type="revolute">',
                f'    <parent link="{parent}"/>',
                f'    <child link="{child}"/>',
                f'    <origin xyz="{xyz}" rpy="0 0 {float(yaw)!r}"/>',
                f'    <axis xyz="{axis}"/>',
                f'    <limit lower="{lo!r}" upper="{hi!r}" effort="0" velocity="0"/>',
                "  </joint>",
            ]
            parent = child
    lines += [
        '  <link name="end"/>',
        '  <joint name="end_fixed" type="fixed">',
        f'    <parent link="{parent}"/>',
        '    <child link="end"/>',
        '    <origin xyz="0 0 0" rpy="0 0 0"/>',
        "  </joint>",
        "</robot>",
        "",
    ]
    return "\n".join(lines)
