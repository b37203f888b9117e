"""URDF export of the trunk's serial chain (two revolute joints per module)."""

from __future__ import annotations


def urdf_string(modules) -> str:
    """The chain of ``modules`` (base to tip) as URDF text: the one description of the chain,
    from which :class:`~hretr_bench.robot.Robot` builds its Pinocchio model.

    Module k contributes the links ``module<k>_cross`` (the U joint's cross) and
    ``module<k>`` (its moving platform), the revolute joints ``module<k>_y`` (axis y, at
    the top of the central link, turned by the module twist about z) and ``module<k>_x``
    (axis x). A fixed joint carries the link ``end`` at the last centre, its z axis the
    end normal. The order of the revolute joints is the order of ``q``.
    """
    lines = ['<?xml version="1.0"?>', '<robot name="hretr">', '  <link name="base"/>']
    parent = "base"
    for k, m in enumerate(modules, start=1):
        lo, hi = -m.theta_max_rad, m.theta_max_rad
        for suffix, axis, child, xyz, yaw in (
            ("y", "0 1 0", f"module{k}_cross", f"0 0 {m.link_length_m!r}", m.twist_rad),
            ("x", "1 0 0", f"module{k}", "0 0 0", 0.0),
        ):
            lines += [
                f'  <link name="{child}"/>',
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
