"""Pure-array kinematics of the trunk: rotations, the point chain, legs and joint angles.

Everything here works on plain NumPy arrays in SI units (m, rad): the NumPy reference of
the compiled geometry :mod:`hretr_bench.core`, which the :class:`~hretr_bench.robot.Robot`
wrapper, the FABRIK reference and the tests use (``tests/test_one_geometry.py`` holds its
chain, :func:`chain_frames`, equal to Pinocchio's). Frames follow the chain of SPEC §1
and the paper's Eq. (1)-(3):

* ``B_k``: module k's base frame at ``P_{k-1}``, ``B_k = F_{k-1} @ Rz(twist_k)``
  (``F_0`` is the world frame).
* ``F_k``: module k's moving-platform frame at ``P_k``, ``F_k = B_k @ Ry(phi_y) @ Rx(phi_x)``
  (the central U joint turns "Y then X", Eq. (1) with the Z term fixed to the twist).
* ``P_k = P_{k-1} + d_k * B_k[:, 2]``: the central link is rigidly normal to the base platform.

Joint angles ``q`` are ordered as the Pinocchio model's joints: ``q[2k] = phi_y`` and
``q[2k+1] = phi_x`` of module ``k+1``.

Leg frames. The legs (Eq. 4-5), their U joints (Eq. 20-23) and spherical joints (Eq. 24-25)
are attached in a frame on each platform. Two models of those frames (:data:`LEG_FRAMES`):

* ``"chain"``, the physical U-joint chain: module k's legs sit in ``B_k`` and ``F_k`` above.
* ``"paper"``, the frames the paper's Table III was computed with: every platform frame is
  built from the platform's normal alone, ``A(n) = Ry(atan2(n_x, n_z)) Rx(-asin n_y)``
  (:func:`normal_frames`), and module k's legs sit in ``A(n_{k-1}) Rz(tau_k)`` and
  ``A(n_k) Rz(tau_k)``, with ``tau_k`` the twists summed up to module k and ``n_j`` the
  normal of platform j (``n_0 = e_z``, then the links' directions, then the end normal).
  Relative to its base frame, the moving frame is then ``Ry Rx Rz(delta_k)`` with a spin
  ``delta_k`` that a U joint does not have: this is not a physical chain.

Both models share ``q``, the chain, the centres and the end normal; only what depends on the
platforms' spin about their normals -- the legs -- differs. Either way a module's legs are
fixed by one rotation, its moving leg frame seen from its base leg frame
(:func:`relative_leg_rotations`), and :func:`leg_values_of_rotation` evaluates them.
"""

from __future__ import annotations

import math

import numpy as np

# Leg attachment angles on every platform, the paper's beta of Eq. (24).
LEG_ANGLES_RAD = np.array([0.0, 2.0 * np.pi / 3.0, 4.0 * np.pi / 3.0])
# The models of the frames the legs are attached in (module docstring); "chain" is physical.
LEG_FRAMES = ("chain", "paper")


def matmul(A, B) -> np.ndarray:
    """``A @ B`` of small (stacked) matrices, (..., m, k) @ (..., k, p) or (..., m, k) @ (k,),
    with the usual broadcasting, summed over k from 0 up in elementwise NumPy.

    NumPy's ``@`` and ``np.dot`` hand float64 products to OpenBLAS, whose kernel (with or
    without fused multiply-adds, summing in which order) is picked at run time by the CPU,
    so the same product can differ in its last bits from one x86-64 machine to another.
    The model's products go through here instead, so that targets, frames and margins are
    the same bits on every CPU (docs/reproducibility.md).
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    if B.ndim == 1:
        out = A[..., 0] * B[0]
        for j in range(1, B.shape[0]):
            out = out + A[..., j] * B[j]
        return out
    out = A[..., :, 0, None] * B[..., 0, None, :]
    for j in range(1, A.shape[-1]):
        out = out + A[..., :, j, None] * B[..., j, None, :]
    return out


def dot3(a, b) -> float:
    """a . b of two 3-vectors in floats, summed in order (no BLAS, :func:`matmul`)."""
    return float(a[0]) * float(b[0]) + float(a[1]) * float(b[1]) + float(a[2]) * float(b[2])


def rot_x(a: float) -> np.ndarray:
    """Rotation about x by ``a`` [rad], (3, 3)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation about y by ``a`` [rad], (3, 3)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation about z by ``a`` [rad], (3, 3)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def ry_rx(phi_y, phi_x) -> np.ndarray:
    """``Ry(phi_y) @ Rx(phi_x)``, broadcast over the angles' shape: (..., 3, 3).

    The rotation of a moving platform relative to its (twisted) base frame: the central U
    joint turns "Y then X" (Eq. 1 with the Z term fixed to the twist). The NumPy reference
    of :func:`hretr_bench.core.ry_rx`.
    """
    a, b = np.asarray(phi_y, dtype=float), np.asarray(phi_x, dtype=float)
    if a.shape != b.shape:
        a, b = np.broadcast_arrays(a, b)
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    R = np.empty((*a.shape, 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = ca, sa * sb, sa * cb
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = 0.0, cb, -sb
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -sa, ca * sb, ca * cb
    return R


def yx_angles_of_direction(v_local: np.ndarray) -> tuple[float, float]:
    """Angles (phi_y, phi_x) with ``Ry(phi_y) Rx(phi_x) e_z = v_local``.

    ``Ry(a) Rx(b) e_z = (cos b sin a, -sin b, cos b cos a)``, so ``phi_x = -asin(v_y)`` in
    [-pi/2, pi/2] and ``phi_y = atan2(v_x, v_z)``: the unique solution with |phi_x| <= pi/2.

    Args:
        v_local: Unit direction in the base frame, (3,).
    """
    vy = min(1.0, max(-1.0, float(v_local[1])))
    return float(np.arctan2(v_local[0], v_local[2])), float(-np.arcsin(vy))


def chain_frames(Q, twists_rad) -> tuple[np.ndarray, np.ndarray]:
    """Base and moving frames of every module of one or N configurations: the chain's
    forward kinematics, the NumPy reference of :func:`hretr_bench.core.frames_and_points`.

    ``B_k = F_(k-1) Rz(twist_k)`` and ``F_k = B_k Ry(phi_y) Rx(phi_x)`` (``F_0`` the world
    frame), each product by :func:`matmul`.

    Args:
        Q: Joint angles [rad], (2n,) or (N, 2n).
        twists_rad: Twist of each module's base frame about its parent's z axis, (n,).

    Returns:
        ``(B, F)``: the base and moving frames, each (n, 3, 3), or (N, n, 3, 3) for N rows.
    """
    Q = np.asarray(Q, dtype=float)
    n = len(twists_rad)
    rows = Q.reshape(-1, 2 * n)
    B = np.empty((rows.shape[0], n, 3, 3))
    F = np.empty((rows.shape[0], n, 3, 3))
    R = np.broadcast_to(np.eye(3), (rows.shape[0], 3, 3))
    for k in range(n):
        R = matmul(R, rot_z(twists_rad[k]))
        B[:, k] = R
        R = matmul(R, ry_rx(rows[:, 2 * k], rows[:, 2 * k + 1]))
        F[:, k] = R
    return (B[0], F[0]) if Q.ndim == 1 else (B, F)


def next_base(B, phi_y, phi_x, twist_rad) -> np.ndarray:
    """One step along the chain from a module's base frame(s) B (..., 3, 3): the next
    module's base frame ``B Ry(phi_y) Rx(phi_x) Rz(twist)`` (the moving frame turned by the
    next module's twist; :func:`chain_frames`' step, the NumPy twin of
    :func:`hretr_bench.core.next_base`)."""
    return matmul(matmul(B, ry_rx(phi_y, phi_x)), rot_z(twist_rad))


def tips_and_normals(
    Q: np.ndarray, twists_rad: np.ndarray, link_lengths_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Tip positions P_n (N, 3) [m] and end normals (N, 3) of N configurations Q (N, 2n):
    ``P_k = P_(k-1) + d_k B_k e_z`` on the frames of :func:`chain_frames`."""
    B, F = chain_frames(np.asarray(Q, dtype=float).reshape(-1, 2 * len(twists_rad)), twists_rad)
    p = np.zeros((B.shape[0], 3))
    for k in range(len(twists_rad)):
        p += link_lengths_m[k] * B[:, k, :, 2]
    return p, F[:, -1, :, 2].copy()


def points_from_frames(B: np.ndarray, link_lengths_m: np.ndarray) -> np.ndarray:
    """Centres P0..Pn [m], (n+1, 3), from the base frames: P_k = P_{k-1} + d_k B_k e_z."""
    steps = B[:, :, 2] * link_lengths_m[:, None]
    return np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])


def q_from_directions(
    link_dirs: np.ndarray, end_normal: np.ndarray, twists_rad: np.ndarray
) -> np.ndarray:
    """Joint angles from the directions of the links P_{k-1}->P_k and the end normal.

    Module k turns link k into link k+1 (the end normal for the last module). The first
    link must be the base normal e_z; the function does not check that (it is a geometric
    property of the chain the caller hands over).

    Args:
        link_dirs: Unit directions of the n links, (n, 3).
        end_normal: Unit end normal, (3,).
        twists_rad: Module twists, (n,).

    Returns:
        Joint angles [rad], (2n,).
    """
    n = len(twists_rad)
    nexts = np.vstack([link_dirs[1:], end_normal[None, :]])
    q = np.empty(2 * n)
    R = np.eye(3)
    for k in range(n):
        R = matmul(R, rot_z(twists_rad[k]))
        v = matmul(R.T, nexts[k])
        v = v / math.sqrt(dot3(v, v))
        phi_y, phi_x = yx_angles_of_direction(v)
        q[2 * k], q[2 * k + 1] = phi_y, phi_x
        R = matmul(R, ry_rx(phi_y, phi_x))
    return q


def bend_angles(q: np.ndarray) -> np.ndarray:
    """Central U-joint angle theta_k of every module [rad], (..., n) of joint angles q
    (..., 2n).

    The angle between links k and k+1 (Eq. 15): ``cos theta = cos(phi_x) cos(phi_y)``.
    """
    q = np.asarray(q, dtype=float)
    c = np.cos(q[..., 0::2]) * np.cos(q[..., 1::2])
    return np.arccos(np.clip(c, -1.0, 1.0))


def leg_endpoints(
    P_base: np.ndarray,
    B: np.ndarray,
    P_moving: np.ndarray,
    F: np.ndarray,
    r_base_m: float,
    r_moving_m: float,
    leg_angles_rad: np.ndarray = LEG_ANGLES_RAD,
) -> tuple[np.ndarray, np.ndarray]:
    """Base points b_i and moving points a_i of one module's three legs (Eq. 4), each (3, 3).

    Leg i is attached at angle beta_i on both platforms, measured in the module's own base
    frame ``B`` and moving frame ``F``.
    """
    u = np.stack([np.cos(leg_angles_rad), np.sin(leg_angles_rad), np.zeros(3)], axis=1)
    b = P_base + r_base_m * matmul(u, B.T)
    a = P_moving + r_moving_m * matmul(u, F.T)
    return b, a


def align_z(R: np.ndarray, z_new: np.ndarray) -> np.ndarray:
    """``R`` turned by the smallest rotation that takes its z axis onto unit ``z_new``."""
    z = R[:, 2]
    axis = cross3(z, z_new)
    s = math.sqrt(dot3(axis, axis))
    c = dot3(z, z_new)
    if s < 1e-15:
        return R if c > 0 else matmul(R, rot_x(np.pi))
    k = axis / s
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return matmul(np.eye(3) + s * K + (1.0 - c) * matmul(K, K), R)


def cross3(a, b) -> np.ndarray:
    """``np.cross`` of two 3-vectors, without its general-case overhead."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def angle_between(a, b):
    """Angle between unit vectors along the last axis [rad]: a float for (3,), else (N,).

    atan2 of |a x b| and a.b stays accurate for tiny angles, where acos does not.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim == 1 and b.ndim == 1:  # one pair: the same formula in floats, no arrays
        a0, a1, a2 = a.tolist()
        b0, b1, b2 = b.tolist()
        c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        return math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), a0 * b0 + a1 * b1 + a2 * b2)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    return np.arctan2(np.sqrt(c0 * c0 + c1 * c1 + c2 * c2), a0 * b0 + a1 * b1 + a2 * b2)


def tangent_basis(n: np.ndarray) -> np.ndarray:
    """Two orthonormal vectors spanning the plane normal to unit ``n``, (2, 3)."""
    helper = (1.0, 0.0, 0.0) if abs(n[0]) < 0.9 else (0.0, 1.0, 0.0)
    t1 = cross3(n, helper)
    t1 /= math.sqrt(dot3(t1, t1))
    return np.stack([t1, cross3(n, t1)])


def leg_values_of_rotation(link_length_m, r_base_m, r_moving_m, gamma0_rad, R):
    """Leg lengths, leg U angles and spherical angles of N modules, each from the rotation
    ``R`` of its moving leg frame relative to its base leg frame, (N, 3, 3).

    A module's legs are fixed by that rotation, so they are computed in its base leg frame
    (base frame = I, moving frame = R): Eq. (5), (20-22) and (24-25). The leg U joint's
    frame at b_i has z along the base platform's normal and x pointing to its centre
    (Section 3.2.2 (3)), the leg direction w_i decomposed in it as ``Ry(phi_y) Rx(phi_x)
    e_z`` like the central joint (the paper's Eq. (22) is this for a frame turned by pi/3;
    here each leg's frame is turned by its own attachment angle beta_i + pi, so that the
    three legs are alike). Each socket's axis is the moving platform's normal tilted by the
    mounting angle gamma_0 towards the centre in the leg's radial plane (Eq. 24 for beta = 0,
    the x-rotation by -beta read as the platform's three-fold symmetry). The scalar
    arguments broadcast to shape (N,).

    Returns:
        ``(lengths (N, 3) [m], leg_u (N, 3, 2) [rad] as (phi_x, phi_y), spherical (N, 3))``.
    """
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    N = R.shape[0]
    d, r_b, r_m, g0 = (
        np.broadcast_to(np.asarray(x, dtype=float).ravel(), (N,))
        for x in (link_length_m, r_base_m, r_moving_m, gamma0_rad)
    )
    beta = LEG_ANGLES_RAD
    u = np.stack([np.cos(beta), np.sin(beta), np.zeros(3)], axis=1)  # (3 legs, 3)
    Ru = matmul(u, np.swapaxes(R, -1, -2))  # the moving attachment directions
    leg = r_m[:, None, None] * Ru - r_b[:, None, None] * u[None]
    leg[..., 2] += d[:, None]
    lengths = np.linalg.norm(leg, axis=2)
    w = leg / lengths[..., None]
    # U-joint frame Rz(beta + pi): z normal, x to the centre
    wx = -(np.cos(beta) * w[..., 0] + np.sin(beta) * w[..., 1])
    wy = np.sin(beta) * w[..., 0] - np.cos(beta) * w[..., 1]
    leg_u = np.stack([-np.arcsin(np.clip(wy, -1.0, 1.0)), np.arctan2(wx, w[..., 2])], axis=2)
    # the socket axis R s_local, s_local = (-sin g0 cos beta, -sin g0 sin beta, cos g0)
    s = -np.sin(g0)[:, None, None] * Ru + np.cos(g0)[:, None, None] * R[:, None, :, 2]
    spherical = np.arccos(np.clip(np.sum(s * w, axis=2), -1.0, 1.0))
    return lengths, leg_u, spherical


def normal_frames(normals) -> np.ndarray:
    """The paper's platform frame of a unit normal n: ``A(n) = Ry(atan2(n_x, n_z)) Rx(-asin
    n_y)``, the frame whose z axis is n. (..., 3) -> (..., 3, 3)."""
    n = np.asarray(normals, dtype=float)
    return ry_rx(np.arctan2(n[..., 0], n[..., 2]), -np.arcsin(np.clip(n[..., 1], -1.0, 1.0)))


def cumulative_twists(twists_rad) -> np.ndarray:
    """tau_k, the twists summed from module 1 to module k, (n,): the spin of module k's
    base frame in a straight chain, and of both its leg frames in the ``"paper"`` model."""
    return np.cumsum(np.asarray(twists_rad, dtype=float))


def chain_normals(Q, twists_rad) -> np.ndarray:
    """Normals of platforms 0..n of N configurations, (N, n+1, 3): ``e_z``, then the links'
    directions P_k -> P_{k+1}, then the end normal (the chain of :func:`frames`)."""
    Q = np.asarray(Q, dtype=float).reshape(-1, 2 * len(twists_rad))
    _, F = chain_frames(Q, twists_rad)
    out = np.empty((Q.shape[0], len(twists_rad) + 1, 3))
    out[:, 0] = (0.0, 0.0, 1.0)
    out[:, 1:] = F[:, :, :, 2]
    return out


def paper_leg_frames(normals, twists_rad) -> tuple[np.ndarray, np.ndarray]:
    """The ``"paper"`` model's leg frames in the world from the platform normals.

    Args:
        normals: Unit normals of platforms 0..n, (..., n+1, 3) (:func:`chain_normals`).
        twists_rad: Module twists, (n,).

    Returns:
        ``(B, F)``, each (..., n, 3, 3): module k's base leg frame ``A(n_{k-1}) Rz(tau_k)``
        and moving leg frame ``A(n_k) Rz(tau_k)``.
    """
    A = normal_frames(normals)
    Rz = np.stack([rot_z(t) for t in cumulative_twists(twists_rad)])
    return matmul(A[..., :-1, :, :], Rz), matmul(A[..., 1:, :, :], Rz)


def paper_relative_rotations(n_base, n_moving, tau_rad) -> np.ndarray:
    """``Rz(-tau) A(n_base)^T A(n_moving) Rz(tau)``: the ``"paper"`` model's moving leg
    frame relative to its base leg frame, broadcast over (..., 3) normals and (...) twists."""
    G = matmul(np.swapaxes(normal_frames(n_base), -1, -2), normal_frames(n_moving))
    tau = np.asarray(tau_rad, dtype=float)
    c, s = np.cos(tau), np.sin(tau)
    Rz = np.zeros((*tau.shape, 3, 3))
    Rz[..., 0, 0], Rz[..., 0, 1], Rz[..., 1, 0], Rz[..., 1, 1] = c, -s, s, c
    Rz[..., 2, 2] = 1.0
    return matmul(matmul(np.swapaxes(Rz, -1, -2), G), Rz)


def relative_leg_rotations(Q, twists_rad, leg_frames: str = "chain") -> np.ndarray:
    """Each module's moving leg frame relative to its base leg frame, (N, n, 3, 3).

    ``"chain"``: the U joint's ``Ry(phi_y) Rx(phi_x)``; ``"paper"``:
    :func:`paper_relative_rotations` of consecutive platform normals. ``Q`` is (N, 2n) or
    (2n,).
    """
    n = len(twists_rad)
    Q = np.asarray(Q, dtype=float).reshape(-1, 2 * n)
    if leg_frames == "chain":
        return ry_rx(Q[:, 0::2], Q[:, 1::2])
    normals = chain_normals(Q, twists_rad)
    return paper_relative_rotations(normals[:, :-1], normals[:, 1:], cumulative_twists(twists_rad))


def paper_module_angles(normals, twists_rad) -> np.ndarray:
    """The paper's per-module (phi_x, phi_y) [rad] from platform normals (..., n+1, 3):
    ``n_k = B_k Ry(phi_y) Rx(phi_x) e_z`` in the ``"paper"`` base frame ``B_k``, (..., n, 2)."""
    B, _ = paper_leg_frames(normals, twists_rad)
    v = matmul(np.swapaxes(B, -1, -2), np.asarray(normals)[..., 1:, :, None])[..., 0]
    phi_y = np.arctan2(v[..., 0], v[..., 2])
    phi_x = -np.arcsin(np.clip(v[..., 1], -1.0, 1.0))
    return np.stack([phi_x, phi_y], axis=-1)


def normals_from_paper_angles(angles, twists_rad) -> np.ndarray:
    """Platform normals 0..n, (n+1, 3), from the paper's per-module (phi_x, phi_y) (n, 2):
    the inverse of :func:`paper_module_angles`, module by module from the base."""
    angles = np.asarray(angles, dtype=float)
    tau = cumulative_twists(twists_rad)
    normals = np.empty((len(twists_rad) + 1, 3))
    normals[0] = (0.0, 0.0, 1.0)
    for k in range(len(twists_rad)):
        B = matmul(normal_frames(normals[k]), rot_z(tau[k]))
        normals[k + 1] = matmul(B, ry_rx(angles[k, 1], angles[k, 0])[:, 2])
    return normals


# Targets farther than this from P1 [m] are aimed at from this distance along the same ray:
# their squared coordinates would overflow, and the iterations use only the direction to
# such a target. Far beyond any reach, so that the answers are those of the real target.
FAR_M = 1e100


def norm3(v) -> np.ndarray | float:
    """Euclidean norm along the last axis of (..., 3), without overflow or underflow."""
    v = np.asarray(v, dtype=float)
    out = np.hypot(np.hypot(v[..., 0], v[..., 1]), v[..., 2])
    return float(out) if out.ndim == 0 else out


def iteration_target(position: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """The point a solver aims at: ``position`` itself unless it lies farther than
    :data:`FAR_M` from ``p1``, then the point at FAR_M along the same ray. (3,) or (N, 3)."""
    offset = position - p1
    if offset.ndim == 1:  # one target: no array overhead on the common path
        distance = math.hypot(offset[0], offset[1], offset[2])
        return position if distance <= FAR_M else p1 + offset * (FAR_M / distance)
    if np.abs(offset).max() <= 0.5 * FAR_M:  # every row well within: no norm to take
        return position
    distance = norm3(offset)
    far = distance > FAR_M
    if not np.any(far):
        return position
    out = np.array(position, dtype=float)  # the other rows untouched, to the last bit
    out[far] = p1 + offset[far] * (FAR_M / distance[far])[:, None]
    return out


def far_target_shift(position: np.ndarray, p1: np.ndarray) -> float:
    """What to add to a distance measured from :func:`iteration_target` to get the distance
    from the target itself: the difference of the two (exact to round-off that far away)."""
    offset = position - p1
    distance = math.hypot(offset[0], offset[1], offset[2])
    return distance - FAR_M if distance > FAR_M else 0.0
