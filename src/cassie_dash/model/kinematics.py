"""Run-time helpers on a compiled Cassie model: loop closure, floor placement, drive I/O.

These work on any model built by :func:`cassie_dash.model.mjcf.load_model` and are meant for
resets (build a consistent initial state from motor angles) and for reading drive quantities in
the units the other layers expect.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from cassie_dash.model import constants as C

#: Fitted foot-crank relation (springs at 0): crank ~= slope * foot + intercept [rad].
CRANK_FOOT_SLOPE = 1.0108
CRANK_FOOT_INTERCEPT = 0.125621

#: Largest Gauss-Newton step per coordinate [rad] in :func:`close_loops`.
MAX_STEP = 0.2

#: Joints solved by :func:`close_loops` (their dofs move; everything else is held).
LOOP_JOINTS: tuple[str, ...] = tuple(
    f"{side}-{j}"
    for side in ("left", "right")
    for j in ("achilles-rod", "tarsus", "foot-crank", "plantar-rod")
)


def _dofs(model: mujoco.MjModel, names: Sequence[str]) -> np.ndarray:
    out: list[int] = []
    for n in names:
        j = model.joint(n)
        width = {0: 6, 1: 3, 2: 1, 3: 1}[int(j.type[0])]
        out.extend(range(int(j.dofadr[0]), int(j.dofadr[0]) + width))
    return np.array(out, dtype=int)


def connect_residuals(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(neq, 3) world-frame gaps [m] of the connect equalities (needs current kinematics)."""
    res = np.zeros((model.neq, 3))
    for i in range(model.neq):
        b1, b2 = model.eq_obj1id[i], model.eq_obj2id[i]
        p1 = data.xpos[b1] + data.xmat[b1].reshape(3, 3) @ model.eq_data[i, 0:3]
        p2 = data.xpos[b2] + data.xmat[b2].reshape(3, 3) @ model.eq_data[i, 3:6]
        res[i] = p1 - p2
    return res


def close_loops(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    tol: float = 1e-12,
    max_iter: int = 50,
    seed: bool = True,
) -> np.ndarray:
    """Return ``qpos`` with the loop joints (achilles ball, tarsus, crank, plantar rod) solved
    so that all connects hold; base, motors and springs are kept. Gauss-Newton, min-norm steps
    (the achilles spin and the planar plantar row are redundant). ``seed`` first sets tarsus,
    crank and plantar rod from the fitted loop relations so that large knee/foot angles reach
    the physical branch; with ``seed=False`` the loop joints of ``qpos`` are the start."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    if seed:  # start from the fitted loop relations (springs at 0), near the right branch
        for leg in (0, 14):
            knee, foot = qpos[14 + leg], qpos[20 + leg]
            data.qpos[16 + leg] = C.TARSUS_KNEE_SLOPE * knee + C.TARSUS_KNEE_INTERCEPT
            data.qpos[18 + leg] = CRANK_FOOT_SLOPE * foot + CRANK_FOOT_INTERCEPT
            data.qpos[19 + leg] = -data.qpos[18 + leg]
        _aim_achilles(model, data)
    dofs = _dofs(model, LOOP_JOINTS)
    jp1, jp2 = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for _ in range(max_iter):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        res = connect_residuals(model, data)
        if np.max(np.abs(res)) < tol:
            break
        jac = np.zeros((3 * model.neq, dofs.size))
        for i in range(model.neq):
            b1, b2 = model.eq_obj1id[i], model.eq_obj2id[i]
            p1 = data.xpos[b1] + data.xmat[b1].reshape(3, 3) @ model.eq_data[i, 0:3]
            p2 = data.xpos[b2] + data.xmat[b2].reshape(3, 3) @ model.eq_data[i, 3:6]
            mujoco.mj_jac(model, data, jp1, None, p1, b1)
            mujoco.mj_jac(model, data, jp2, None, p2, b2)
            jac[3 * i : 3 * i + 3] = (jp1 - jp2)[:, dofs]
        step = np.linalg.lstsq(jac, -res.ravel(), rcond=1e-10)[0]
        step *= min(1.0, MAX_STEP / max(np.max(np.abs(step)), 1e-300))  # damped far away
        dq = np.zeros(model.nv)
        dq[dofs] = step
        mujoco.mj_integratePos(model, data.qpos, dq, 1.0)
    return data.qpos.copy()


def _aim_achilles(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Turn each achilles rod (ball joint) so that its axis points at its heel-spring anchor."""
    mujoco.mj_kinematics(model, data)
    for i in range(model.neq):
        b1, b2 = model.eq_obj1id[i], model.eq_obj2id[i]
        jnt = model.body_jntadr[b1]
        if model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_BALL:
            continue
        rot = data.xmat[b1].reshape(3, 3)
        target = data.xpos[b2] + data.xmat[b2].reshape(3, 3) @ model.eq_data[i, 3:6]
        direction = target - data.xpos[b1]
        axis_w = np.cross(rot[:, 0], direction / np.linalg.norm(direction))
        sin = np.linalg.norm(axis_w)
        if sin < 1e-12:
            continue
        angle = float(np.arcsin(min(sin, 1.0)))
        if rot[:, 0] @ direction < 0:
            angle = np.pi - angle
        dq, adr = np.zeros(4), model.jnt_qposadr[jnt]
        mujoco.mju_axisAngle2Quat(dq, rot.T @ (axis_w / sin), angle)
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, data.qpos[adr : adr + 4].copy(), dq)
        data.qpos[adr : adr + 4] = q
    mujoco.mj_kinematics(model, data)


def lowest_foot_z(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Lowest world z [m] of the two foot capsules (needs current kinematics)."""
    low = np.inf
    for g in C.FOOT_GEOMS:
        gid = model.geom(g).id
        axis = data.geom_xmat[gid].reshape(3, 3)[:, 2]
        half = model.geom_size[gid, 1]
        for s in (-1.0, 1.0):
            low = min(low, data.geom_xpos[gid, 2] + s * half * axis[2] - model.geom_size[gid, 0])
    return float(low)


def standing_qpos(model: mujoco.MjModel, motor_q: Sequence[float] | None = None) -> np.ndarray:
    """Upright standing pose: motors at ``motor_q`` (default NEUTRAL), springs at 0, loops
    closed and the pelvis lowered/raised so the lowest foot point touches the floor."""
    qpos = C.NOMINAL_QPOS.copy()
    if motor_q is not None:
        qpos[list(C.MOTOR_QPOS_IDX)] = motor_q
    qpos = close_loops(model, qpos)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    qpos[2] -= lowest_foot_z(model, data)
    return qpos


def init_ctrl_history(
    model: mujoco.MjModel, data: mujoco.MjData, ctrl: Sequence[float] | None = None
) -> None:
    """Fill the delay buffers (``delay_steps > 0``) with ``ctrl`` (default ``data.ctrl``).

    Call after ``mj_resetData``/``mj_resetDataKeyframe``: the buffers are zeroed there, which
    would make the first delayed targets 0 rad. No-op for models without delay."""
    values = np.asarray(data.ctrl if ctrl is None else ctrl, dtype=float)
    for i in range(model.nu):
        n = int(model.actuator_history[i, 0])
        if n > 0:
            buf = np.full((n, int(model.actuator_ctrlnum[i])), values[i])
            mujoco.mj_initCtrlHistory(model, data, i, None, buf)


def joint_torque(data: mujoco.MjData) -> np.ndarray:
    """Drive torques, joint side [N m] (MOTOR_NAMES order)."""
    return data.actuator_force.copy()


def motor_torque(data: mujoco.MjData) -> np.ndarray:
    """Drive torques, motor side [N m] (= joint torque / GEAR)."""
    return data.actuator_force / C.GEAR


def set_spring_stiffness(model: mujoco.MjModel, shin: float, heel: float) -> None:
    """Change the shin and heel spring stiffness [N m/rad] of a compiled model in place."""
    for name in C.SPRING_NAMES:
        model.jnt_stiffness[model.joint(name).id] = shin if name.endswith("shin") else heel


#: Where the PD gains live in ``actuator_gainprm``/``actuator_biasprm``. A ``general`` drive has
#: gain kp = gainprm[0] and bias (0, -kp, -kd); a ``dcmotor`` drive has gainprm =
#: (R, K, ., ., kp, ki, kd, Vmax, ...) with a zero bias.
DCMOTOR_KP, DCMOTOR_KD = 4, 6


def write_pd_gains(
    gaintype: np.ndarray,
    gainprm: np.ndarray,
    biasprm: np.ndarray,
    kp: np.ndarray | Sequence[float],
    kd: np.ndarray | Sequence[float],
) -> None:
    """Write joint-side PD gains into gain/bias parameter arrays, in place.

    ``gaintype`` is ``model.actuator_gaintype`` (nu,); ``gainprm``/``biasprm`` are (..., nu, 10)
    (an MjModel's fields or per-world batch copies); ``kp``/``kd`` broadcast to (..., nu).
    Works for both drive variants (``general`` and ``dcmotor``), so randomizers need not know
    which one the model uses. Use it instead of scaling gainprm[0]/biasprm[1:3] directly: on a
    dcmotor those slots are the winding resistance and unused."""
    kp, kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
    dc = np.asarray(gaintype) == int(mujoco.mjtGain.mjGAIN_DCMOTOR)
    kp_b, kd_b = np.broadcast_to(kp, gainprm.shape[:-1]), np.broadcast_to(kd, gainprm.shape[:-1])
    gainprm[..., DCMOTOR_KP] = np.where(dc, kp_b, gainprm[..., DCMOTOR_KP])
    gainprm[..., DCMOTOR_KD] = np.where(dc, kd_b, gainprm[..., DCMOTOR_KD])
    gainprm[..., 0] = np.where(dc, gainprm[..., 0], kp_b)
    biasprm[..., 1] = np.where(dc, biasprm[..., 1], -kp_b)
    biasprm[..., 2] = np.where(dc, biasprm[..., 2], -kd_b)


def set_pd_gains(
    model: mujoco.MjModel, kp: np.ndarray | Sequence[float], kd: np.ndarray | Sequence[float]
) -> None:
    """Set the joint-side PD gains [N m/rad, N m s/rad] of a compiled model in place."""
    write_pd_gains(model.actuator_gaintype, model.actuator_gainprm, model.actuator_biasprm, kp, kd)


def pd_gains(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Joint-side PD gains (kp, kd) of a compiled model, MOTOR_NAMES order."""
    dc = model.actuator_gaintype == int(mujoco.mjtGain.mjGAIN_DCMOTOR)
    g, b = model.actuator_gainprm, model.actuator_biasprm
    kp = np.where(dc, g[:, DCMOTOR_KP], g[:, 0])
    kd = np.where(dc, g[:, DCMOTOR_KD], -b[:, 2])
    return kp.copy(), kd.copy()
