"""The project's NLP in CasADi, one builder shared by the optimisation solvers.

For joint angles q (2n variables) and parameters (P_t, n_t, t1, t2, q0)::

    minimise    ||q - q0||^2
    subject to  P_n(q) = P_t                                   (3 equalities)
                t1 . n_n(q) = 0,  t2 . n_n(q) = 0               (2 equalities)
                n_t . n_n(q) >= 0                               (picks n_t, not -n_t)
                per module: cos(phi_x) cos(phi_y) >= cos(theta_max)       (Eq. 15)
                            l_b <= ||leg_i|| <= l_b + l_r                 (Eq. 14)
                            |phi_x,i|, |phi_y,i| <= leg_u_max             (Eq. 20-23)
                            eta_i <= spherical_max                        (Eq. 24-25)
                |q_j| <= theta_max                              (joint bounds)

The end normal is a unit vector with two degrees of freedom, so ``n_n = n_t`` is written
as two equalities on a basis (t1, t2) of the plane normal to n_t, plus one inequality: a
solver then sees 5 independent equalities, not 3 redundant ones. A position-only target
drops the normal rows.

Under the ``"chain"`` leg frames every mechanical constraint depends on its own module's
two angles only (a module's legs are fixed in its base frame), so each is written on
(phi_y, phi_x); under ``"paper"`` on the rotation between its two leg frames built from the
chain's platform normals. Both with unit leg directions, in units close to metres and
radians. The inequalities are backed off by ``backoff`` so that a solver's admissible
violation cannot make the shared evaluator see a broken limit.

The forward kinematics is a CasADi SX expression built by walking the Pinocchio model's
joints and placements (PyPI's ``pin`` has no ``pinocchio.casadi``). :func:`build_nlp`
gives the rows; :mod:`~hretr_bench.solvers.ipopt` and :mod:`~hretr_bench.solvers.sqp`
hand them to their ``nlpsol``, and :mod:`~hretr_bench.solvers.dls_qp` linearises the
mechanical rows in its QP step.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import casadi as ca
import numpy as np

from hretr_bench import geometry as geo
from hretr_bench.solvers._shared import OBJECTIVES


def _axis_rotation(kind: str, angle):
    c, s = ca.cos(angle), ca.sin(angle)
    if kind == "JointModelRX":
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if kind == "JointModelRY":
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    if kind == "JointModelRZ":
        return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    raise ValueError(f"casadi_fk: joint type {kind} is not supported (revolute x/y/z only)")


def casadi_placements(model, q) -> list:
    """Every joint's placement in the world as CasADi expressions in q, walking the
    Pinocchio model: the chain's forward kinematics, written once for every NLP.

    Args:
        model: A ``pinocchio.Model`` of revolute joints about x, y or z.
        q: A CasADi vector (SX or MX) of the model's ``nq`` joint positions.

    Returns:
        ``[(R, p), ...]``, joint by joint (the universe first): each joint's rotation (3x3)
        and position (3) in the world frame.
    """
    oMi = [(ca.SX.eye(3) if isinstance(q, ca.SX) else ca.MX.eye(3), ca.DM.zeros(3))]
    for j in range(1, model.njoints):
        R_parent, p_parent = oMi[model.parents[j]]
        M = model.jointPlacements[j]
        joint = model.joints[j]
        p = p_parent + R_parent @ ca.DM(M.translation)
        R = R_parent @ ca.DM(M.rotation) @ _axis_rotation(joint.shortname(), q[joint.idx_q])
        oMi.append((R, p))
    return oMi


def casadi_fk(model, frame_id: int, q, placements=None):
    """Placement of frame ``frame_id`` as CasADi expressions (:func:`casadi_placements`).

    Args:
        model: A ``pinocchio.Model`` of revolute joints about x, y or z.
        frame_id: The frame whose placement is wanted.
        q: A CasADi vector (SX or MX) of the model's ``nq`` joint positions.
        placements: The joints' placements at q, if already built.

    Returns:
        ``(R, p)``: the frame's rotation (3x3) and position (3) in the world frame.
    """
    oMi = casadi_placements(model, q) if placements is None else placements
    frame = model.frames[frame_id]
    R_joint, p_joint = oMi[frame.parentJoint]
    return (
        R_joint @ ca.DM(frame.placement.rotation),
        p_joint + R_joint @ ca.DM(frame.placement.translation),
    )


def _normal_frame(n):
    """The paper's platform frame A(n) = Ry(atan2(n_x, n_z)) Rx(-asin n_y) of a unit normal
    (geometry.normal_frames, core.direction_frame), from ratios of its components; at
    n_x = n_z = 0, atan2(0, 0) = 0."""
    cx = ca.sqrt(n[0] ** 2 + n[2] ** 2)
    tilted = cx > 0
    cy = ca.if_else(tilted, n[2] / cx, 1.0)
    sy = ca.if_else(tilted, n[0] / cx, 0.0)
    sx = -n[1]
    return ca.vertcat(
        ca.horzcat(cy, sy * sx, n[0]),
        ca.horzcat(0, cx, n[1]),
        ca.horzcat(-sy, cy * sx, n[2]),
    )


def relative_leg_rotations(robot, q, placements=None) -> list:
    """Each module's moving leg frame relative to its base leg frame, as CasADi expressions
    in q: the U joint's Ry Rx under the ``"chain"`` leg frames; under ``"paper"``,
    Rz(-tau) A(n_{k-1})^T A(n_k) Rz(tau) of the chain's platform normals, the z axes of the
    modules' moving frames (:func:`casadi_placements`, or ``placements`` if already built;
    geometry.relative_leg_rotations)."""
    turns = [
        _axis_rotation("JointModelRY", q[2 * k]) @ _axis_rotation("JointModelRX", q[2 * k + 1])
        for k in range(robot.n_modules)
    ]
    if robot.leg_frames == "chain":
        return turns
    oMi = casadi_placements(robot.model, q) if placements is None else placements
    out = []
    base_normal = ca.DM([0.0, 0.0, 1.0])
    for k, tau in enumerate(geo.cumulative_twists(robot.twists_rad)):
        # module k's moving frame F_k: the placement of its second joint (Rx)
        normal = oMi[robot.model.getJointId(f"module{k + 1}_x")][0][:, 2]
        spin = ca.DM(geo.rot_z(tau))
        out.append(spin.T @ _normal_frame(base_normal).T @ _normal_frame(normal) @ spin)
        base_normal = normal
    return out


class NlpChain:
    """The chain in CasADi for the limits' NLP rows (:meth:`hretr_bench.limits.Limit.rows`):
    the joint angles, the joints' placements (:func:`casadi_placements`), each module's
    moving leg frame in its base leg frame (:func:`relative_leg_rotations`: the one place
    the CasADi model tells the leg-frame models apart), its legs (each built once, shared by
    the limits that read it) and the platform centres.

    Attributes:
        robot: The robot.
        q: The joint angles (SX or MX, nq).
        placements: Every joint's (R, p) in the world.
        u_rows: How the leg U joints' two-sided limits are written
            (:data:`hretr_bench.limits.U_JOINT_ROWS`).
    """

    def __init__(self, robot, q, placements=None, u_rows: str = "sides") -> None:
        self.robot, self.q, self.u_rows = robot, q, u_rows
        self.placements = casadi_placements(robot.model, q) if placements is None else placements
        self._rotations = relative_leg_rotations(robot, q, self.placements)
        self._legs: dict = {}
        self._frames: dict = {}

    def angles(self, k: int) -> tuple:
        """Module k's U-joint angles (phi_y, phi_x)."""
        return self.q[2 * k], self.q[2 * k + 1]

    def leg_rotation(self, k: int):
        """Module k's moving leg frame relative to its base leg frame (3x3)."""
        return self._rotations[k]

    def leg(self, k: int, i: int) -> tuple:
        """Module k's leg i in its base leg frame (Eq. 4-5): the vector d e_z + r_m R u -
        r_b u (u = (cos beta_i, sin beta_i, 0)), its length and its unit direction."""
        if (k, i) not in self._legs:
            m, beta = self.robot.modules[k], geo.LEG_ANGLES_RAD[i]
            u = ca.DM([math.cos(beta), math.sin(beta), 0.0])
            leg = (
                ca.DM([0.0, 0.0, m.link_length_m])
                + m.r_moving_m * (self._rotations[k] @ u)
                - m.r_base_m * u
            )
            length = ca.sqrt(ca.dot(leg, leg))
            self._legs[k, i] = (leg, length, leg / length)
        return self._legs[k, i]

    def world_leg_frames(self, k: int) -> tuple:
        """Module k's base and moving leg frames in the world (3x3 each): under ``"chain"``
        the chain's frames (the moving one the placement of its Rx joint), under
        ``"paper"`` A(n_(k-1)) Rz(tau_k) and A(n_k) Rz(tau_k); the moving one is the base
        one turned by :meth:`leg_rotation`."""
        if k not in self._frames:
            moving = self.placements[2 * k + 2][0]
            if self.robot.leg_frames == "chain":
                base = moving @ self._rotations[k].T
            else:
                tau = geo.cumulative_twists(self.robot.twists_rad)[k]
                below = ca.DM([0.0, 0.0, 1.0]) if k == 0 else self.placements[2 * k][0][:, 2]
                base = _normal_frame(below) @ ca.DM(geo.rot_z(tau))
            self._frames[k] = (base, base @ self._rotations[k])
        return self._frames[k]

    def leg_points(self, k: int, i: int) -> tuple:
        """Module k's leg i's attachment points b_i and a_i in the world (Eq. 4)."""
        m, beta = self.robot.modules[k], geo.LEG_ANGLES_RAD[i]
        u = ca.DM([math.cos(beta), math.sin(beta), 0.0])
        base, moving = self.world_leg_frames(k)
        centres = self.centres
        return centres[k] + m.r_base_m * (base @ u), centres[k + 1] + m.r_moving_m * (moving @ u)

    @property
    def centres(self) -> list:
        """The platform centres P0..Pn (each 3): module k's U joint sits at P_k."""
        return [ca.DM.zeros(3)] + [
            self.placements[2 * k + 1][1] for k in range(self.robot.n_modules)
        ]


def limit_rows(robot, chain: NlpChain, slack=None) -> list:
    """Every row of the robot's limits (``robot.limits``, :class:`hretr_bench.limits.Row`),
    ordered along the chain: by module, then leg, then the limit's place in the list (a
    module's rows together; rows of no module last)."""
    n = robot.n_modules
    rows = []
    for order, limit in enumerate(robot.limits):
        for row in limit.rows(chain, slack):
            module = n if row.module is None else row.module
            rows.append(((module, -1 if row.leg is None else row.leg, order), row))
    rows.sort(key=lambda item: item[0])
    return [row for _, row in rows]


@dataclass
class Nlp:
    """The NLP's symbols and rows (:func:`build_nlp`).

    Attributes:
        q: The joint angles (SX, nq).
        x: The decision variables: q, or (q, t) for the margin objective.
        params: The parameters (P_t, n_t, t1, t2, q0), 15 + nq (SX).
        f: The objective (:func:`build_nlp`): least motion ||q - q0||^2 by default.
        lbx, ubx: The bounds of x (the joint bounds, and [0, 1] for t).
        g: Every row, the n_eq equalities first, then the normal's sign, then the
            mechanical rows module by module.
        lbg, ubg: The rows' bounds (the mechanical ones backed off).
        n_eq: How many of the rows are equalities (the target's).
        n_task: How many rows are about the target (its equalities and the normal's sign);
            the mechanical rows follow them.
        p_end: The tip position (SX, 3). normal: The end normal (SX, 3).
    """

    q: ca.SX
    x: ca.SX
    params: ca.SX
    f: ca.SX
    g: ca.SX
    lbg: np.ndarray
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    n_eq: int
    n_task: int
    p_end: ca.SX
    normal: ca.SX

    def as_dict(self) -> dict:
        """The ``{"x", "p", "f", "g"}`` dict that ``casadi.nlpsol`` takes."""
        return {"x": self.x, "p": self.params, "f": self.f, "g": self.g}


def parameters(target, q0: np.ndarray) -> np.ndarray:
    """The NLP's parameter vector for a target and a least-motion reference q0."""
    n_t = target.normal if target.normal is not None else np.array([0.0, 0.0, 1.0])
    t1, t2 = geo.tangent_basis(n_t)
    return np.concatenate([target.position, n_t, t1, t2, q0])


# The weight of the least-motion term that makes the margin and bend optima unique (the
# trunk's 7 redundant DOF leave them flat in some directions); small against their own.
REGULARISATION = 1e-4
BEND_SMOOTHING = 1e-2  # delta of sqrt(2 (1 - cos theta) + delta^2) ~ theta, smooth at 0: 20
# random targets, delta 1e-3: total bend 1.2520 rad, 186 ms median; 1e-2: 1.2602 rad, 46 ms


def build_nlp(
    robot,
    with_normal: bool,
    constraints: bool,
    backoff: float,
    u_rows: str = "sides",
    objective: str = "motion",
) -> Nlp:
    """The NLP of the module docstring for ``robot``, in CasADi SX, with the objective:

    - ``"motion"``: ||q - q0||^2 (the default);
    - ``"bend"``: the total bend sum_k theta_k, as sum_k sqrt(2 (1 - cos theta_k) +
      delta^2) (2 sin(theta/2), smoothed at 0 by :data:`BEND_SMOOTHING`), plus
      :data:`REGULARISATION` ||q - q0||^2;
    - ``"margin"``: the largest t such that every limit keeps a normalised margin >= t
      (the limits' rows with a slack, :meth:`hretr_bench.limits.Limit.rows`; t a variable
      after q, 0 <= t <= 1), that is -t + :data:`REGULARISATION` ||q - q0||^2. It needs
      the limits (``constraints``) and the ``"sides"`` rows.
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"build_nlp: objective must be one of {OBJECTIVES}, got {objective!r}")
    nq = robot.nq
    q = ca.SX.sym("q", nq)
    slack = ca.SX.sym("t") if objective == "margin" else None
    if slack is not None and not constraints:
        raise ValueError("build_nlp: the margin objective needs the limits (constraints)")
    p_t = ca.SX.sym("p_t", 3)
    n_t = ca.SX.sym("n_t", 3)
    t1 = ca.SX.sym("t1", 3)
    t2 = ca.SX.sym("t2", 3)
    q0 = ca.SX.sym("q0", nq)
    placements = casadi_placements(robot.model, q)
    R_end, p_end = casadi_fk(robot.model, robot.end_frame_id, q, placements)
    normal = R_end[:, 2]
    # The tip's position equalities, unless the tip does not move at all (one module: the
    # tip is P1, fixed). Constant rows would leave more equalities than variables; the
    # framework judges the position either way (Eq. 6-7).
    tip_moves = bool(ca.depends_on(p_end, q))
    g = [p_end - p_t] if tip_moves else []
    lbg = [0.0] * 3 if tip_moves else []
    ubg = [0.0] * 3 if tip_moves else []
    if with_normal:
        g += [ca.dot(t1, normal), ca.dot(t2, normal)]
        lbg += [0.0, 0.0]
        ubg += [0.0, 0.0]
    n_eq = len(lbg)
    if with_normal:
        g.append(ca.dot(n_t, normal))
        lbg.append(0.0)
        ubg.append(math.inf)
    n_task = len(lbg)
    if constraints:
        for row in limit_rows(robot, NlpChain(robot, q, placements, u_rows), slack):
            g.append(row.expr)
            lbg.append(row.lower + backoff)
            ubg.append(row.upper - backoff)
        lbx, ubx = robot.joint_limits()
    else:
        lbx, ubx = np.full(nq, -np.inf), np.full(nq, np.inf)
    motion = ca.sumsqr(q - q0)
    x, lbx, ubx = q, np.asarray(lbx, dtype=float), np.asarray(ubx, dtype=float)
    if objective == "motion":
        f = motion
    elif objective == "bend":
        c = ca.cos(q[0::2]) * ca.cos(q[1::2])
        f = ca.sum1(ca.sqrt(2.0 * (1.0 - c) + BEND_SMOOTHING**2)) + REGULARISATION * motion
    else:
        f = -slack + REGULARISATION * motion
        x = ca.vertcat(q, slack)
        lbx, ubx = np.append(lbx, 0.0), np.append(ubx, 1.0)
    return Nlp(
        q=q,
        x=x,
        params=ca.vertcat(p_t, n_t, t1, t2, q0),
        f=f,
        g=ca.vertcat(*g),
        lbg=np.array(lbg, dtype=float),
        ubg=np.array(ubg, dtype=float),
        lbx=lbx,
        ubx=ubx,
        n_eq=n_eq,
        n_task=n_task,
        p_end=p_end,
        normal=normal,
    )


class IterateRecorder(ca.Callback):
    """An ``nlpsol`` iteration callback that keeps each iterate (for the error history,
    where ``record``) and stops the solver once ``limit`` iterations are done (IPOPT's own
    ``max_iter`` is fixed when the solver is built; this one is set before each call, so
    that one built solver serves every iteration cap). Set ``limit`` and clear
    ``iterates`` before each call (:meth:`start`)."""

    def __init__(self, nx: int, ng: int, np_: int, record: bool = True) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng, self.np_, self.record = nx, ng, np_, record
        self.iterates: list[np.ndarray] = []
        self.limit, self.calls = 0, 0
        self.construct("hretr_iterates", {})

    def start(self, limit: int) -> None:
        self.iterates.clear()
        self.limit, self.calls = int(limit), 0

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        sizes = {
            "f": 1,
            "x": self.nx,
            "lam_x": self.nx,
            "g": self.ng,
            "lam_g": self.ng,
            "lam_p": self.np_,
        }
        return ca.Sparsity.dense(sizes[name], 1)

    def eval(self, args):
        if self.record:
            self.iterates.append(np.array(args[0]).ravel())
        self.calls += 1  # the call at iteration k is the (k + 1)-th
        return [1 if self.calls > self.limit else 0]  # 1: stop here


# A clearance row of a pair the broad phase puts further than this beyond the safety
# distance [m] is its lower bound (ClearanceRows): exact where it can bind, cheap elsewhere.
FAR_ROW_M = 0.15


class _Rows(ca.Callback):
    """A CasADi callback of the joint angles and a packed scene, one dense output."""

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1


class ClearanceRows(_Rows):
    """A scene's clearance as NLP rows: every (body, obstacle) pair's signed distance, by
    the distance core (:mod:`hretr_bench.distance`: exact where the broad phase puts it
    within :data:`FAR_ROW_M` of the safety distance, its conservative lower bound beyond,
    :func:`hretr_bench.distance.nlp_rows`), as a CasADi function of the joint angles q and
    the scene packed as parameters (:func:`hretr_bench.distance.pack_scene`), so that one
    NLP serves every scene of ``n_obstacles`` obstacles. Its Jacobian is the core's
    gradients; the rows' curvature is left out of the Hessian (:class:`_ClearanceJacobian`'s
    derivative is zero), as the SQP's ``hessian="target"`` leaves out every limit's."""

    def __init__(self, robot, model, n_obstacles: int) -> None:
        ca.Callback.__init__(self)
        from hretr_bench import distance  # noqa: PLC0415 - numba

        self._dc = distance
        self.robot, self.nq = robot, robot.nq
        self.bodies = distance.body_model(robot, model)
        # beyond this [m] a pair's row is the broad phase's lower bound (conservative,
        # never binding: the safety distance is 5 mm), not its exact distance
        self.far = float(model.safety_m) + FAR_ROW_M
        self.n_rows = distance.body_count(robot.n_modules) * n_obstacles
        self.n_params = distance.SCENE_FIELDS * n_obstacles
        self._pl, self._work = distance.placement_work(robot.n_modules), distance.pair_work()
        self._D, self._G = np.empty(self.n_rows), np.empty((self.n_rows, self.nq))
        self._none = np.empty((0, self.nq))
        self._at = None  # (q, scene vector) of the last evaluation with gradients
        self._jacobian = _ClearanceJacobian(self)
        self.construct("hretr_clearance", {"enable_fd": False})

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.nq if i == 0 else self.n_params, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self.n_rows, 1)

    def evaluate(self, q, flat, gradients: bool) -> None:
        """The distances (and with ``gradients`` their gradients) at (q, the packed
        scene) into the buffers: an NLP solver's trial points need the values only, its
        accepted ones the gradients too (once per point)."""
        q = np.array(q, dtype=float).ravel()
        flat = np.array(flat, dtype=float).ravel()
        at = self._at
        if at is not None and np.array_equal(q, at[0]) and np.array_equal(flat, at[1]):
            return
        self._dc.nlp_rows(
            q, self.robot.arrays, self.bodies, self._dc.unpack_scene(flat), self.far,
            self._pl, self._work, self._D, self._G if gradients else self._none,
        )  # fmt: skip
        self._at = (q, flat) if gradients else None

    def eval(self, args):
        self.evaluate(args[0], args[1], False)
        return [self._D.copy()]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        return self._jacobian.function(name, inames, onames)


class _ClearanceJacobian(_Rows):
    """The Jacobian of :class:`ClearanceRows` in q (the scene's parameters are not
    differentiated), whose own derivative is zero: the rows enter the Hessian linear."""

    def __init__(self, rows: ClearanceRows) -> None:
        ca.Callback.__init__(self)
        self.rows = rows
        self.construct("hretr_clearance_jacobian", {"enable_fd": False})

    def get_sparsity_in(self, i):
        return self.rows.get_sparsity_in(i)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self.rows.n_rows, self.rows.nq)

    def eval(self, args):
        self.rows.evaluate(args[0], args[1], True)
        return [self.rows._G.copy()]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        # (q, scene, nominal J) -> (dJ/dq, dJ/dscene): zero, as sparse as can be
        m, nq, npar = self.rows.n_rows, self.rows.nq, self.rows.n_params
        args = [ca.MX.sym("q", nq), ca.MX.sym("scene", npar), ca.MX.sym("out", m, nq)]
        outs = [ca.MX(ca.Sparsity(m * nq, nq)), ca.MX(ca.Sparsity(m * nq, npar))]
        return ca.Function(name, args, outs, inames, onames)

    def function(self, name, inames, onames):
        """The Jacobian of the rows as :meth:`ClearanceRows.get_jacobian` returns it:
        (q, scene, nominal rows) -> (d rows / dq, d rows / d scene = 0)."""
        m, nq, npar = self.rows.n_rows, self.rows.nq, self.rows.n_params
        q, flat, _ = ca.MX.sym("q", nq), ca.MX.sym("scene", npar), ca.MX.sym("out", m)
        return ca.Function(
            name, [q, flat, _], [self(q, flat), ca.MX(ca.Sparsity(m, npar))], inames, onames
        )


class BufferedFunction:
    """A CasADi function of dense vector inputs, called through its buffer interface: a
    fraction of the ordinary call's overhead (dls-qp's limit rows and their Jacobian, chain
    leg frames: 25 against 107 us a call). Each thread has buffers of its own; a call takes
    the inputs as 1-D arrays and returns a copy of each output, a vector as (n,) and a
    matrix row-major as (rows, cols)."""

    def __init__(self, name: str, inputs: list, outputs: list) -> None:
        self.function = ca.Function(name, inputs, [ca.densify(o) for o in outputs])
        self._in = [self.function.numel_in(i) for i in range(self.function.n_in())]
        self._out = [self.function.size_out(i) for i in range(self.function.n_out())]
        self._local = threading.local()

    def __call__(self, *args) -> list[np.ndarray]:
        local = self._local
        if not hasattr(local, "run"):
            buffer, local.run = self.function.buffer()
            local.args = [np.zeros(n) for n in self._in]
            local.res = [np.zeros(rows * cols) for rows, cols in self._out]
            for i, a in enumerate(local.args):
                buffer.set_arg(i, memoryview(a))
            for i, r in enumerate(local.res):
                buffer.set_res(i, memoryview(r))
            local.buffer = buffer  # kept alive with the arrays it points at
        for a, value in zip(local.args, args, strict=True):
            a[:] = value
        local.run()
        return [  # CasADi's buffers are column-major
            r.copy() if cols == 1 else np.ascontiguousarray(r.reshape(cols, rows).T)
            for r, (rows, cols) in zip(local.res, self._out, strict=True)
        ]
