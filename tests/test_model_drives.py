"""Tests of the model's drives: PD inside the model vs a Python PD, the torque-speed limit,
the target delay, and PD gains changed at run time."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cassie_dash.model import constants as C
from cassie_dash.model import kinematics as K
from cassie_dash.model.mjcf import ModelConfig, load_model

MQ, MV = list(C.MOTOR_QPOS_IDX), list(C.MOTOR_QVEL_IDX)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model()


# --- drives ------------------------------------------------------------------------------------


def _pd_ref(cfg: ModelConfig, ctrl: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    tau = np.asarray(cfg.kp) * (ctrl - q) - np.asarray(cfg.kd) * qd
    return np.clip(tau, -C.JOINT_TORQUE_LIMIT, C.JOINT_TORQUE_LIMIT)


def test_pd_matches_reference_every_step() -> None:
    cfg = ModelConfig(torque_speed_limit=False, scene=False, kp=tuple(C.KP * 3))
    m = load_model(cfg)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    rng = np.random.default_rng(1)
    lo, hi = m.actuator_ctrlrange.T
    saturated = 0
    for n in range(600):
        if n % 50 == 0:  # far targets (saturating) alternating with near ones
            spread = 1.5 if (n // 50) % 2 else 0.05
            d.ctrl[:] = np.clip(C.NEUTRAL + rng.normal(0.0, spread, C.NU), lo, hi)
        q, qd = d.qpos[MQ].copy(), d.qvel[MV].copy()
        mujoco.mj_step(m, d)
        ref = _pd_ref(cfg, d.ctrl, q, qd)
        np.testing.assert_allclose(d.actuator_force * m.actuator_gear[:, 0], ref, atol=1e-9)
        saturated += int(np.sum(np.abs(ref) >= C.JOINT_TORQUE_LIMIT - 1e-12))
    assert saturated > 100
    np.testing.assert_allclose(K.motor_torque(d) * C.GEAR, d.actuator_force)


def test_torque_speed_limit(model: mujoco.MjModel) -> None:
    cfg = ModelConfig()
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, 0)
    tmax, w0 = C.JOINT_TORQUE_LIMIT, C.NOLOAD_SPEED_JOINT
    lo, hi = model.actuator_ctrlrange.T
    for frac in (0.0, 0.2, 0.5, 0.7, 0.9, 0.99):
        for sign in (1.0, -1.0):
            w = sign * frac * w0
            for target in (lo, hi, d.qpos[MQ] + 1e-3 * sign):
                d.qvel[:] = 0.0
                d.qvel[MV] = w
                d.ctrl[:] = target
                mujoco.mj_forward(model, d)
                cmd = np.asarray(cfg.kp) * (d.ctrl - d.qpos[MQ]) - np.asarray(cfg.kd) * w
                tlim = np.clip(2 * tmax * (1 - np.abs(w) / w0), 0, tmax)
                motoring = np.sign(cmd) == np.sign(w)
                formula = np.sign(cmd) * np.minimum(np.abs(cmd), tlim)
                braking = np.sign(cmd) * np.minimum(np.abs(cmd), tmax)
                expect = np.where(motoring | (w == 0), formula, braking)
                np.testing.assert_allclose(d.actuator_force, expect, atol=1e-9, rtol=1e-12)


def test_actuator_delay() -> None:
    k = 6
    cfg = ModelConfig(delay_steps=k, torque_speed_limit=False, gravity=0.0, scene=False)
    m = load_model(cfg)
    assert m.actuator_delay[0] == pytest.approx(k * cfg.timestep)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    K.init_ctrl_history(m, d)
    targets = []
    for n in range(40):
        d.ctrl[:] = C.NEUTRAL + (0.2 if n >= 10 else 0.0)
        targets.append(d.ctrl.copy())
        q, qd = d.qpos[MQ].copy(), d.qvel[MV].copy()
        mujoco.mj_step(m, d)
        seen = targets[n - k] if n >= k else C.NEUTRAL
        np.testing.assert_allclose(d.actuator_force, _pd_ref(cfg, seen, q, qd), atol=1e-9)


@pytest.mark.parametrize("tsl", [True, False])
def test_runtime_pd_gains(tsl: bool) -> None:
    cfg = ModelConfig(torque_speed_limit=tsl, scene=False)
    m = load_model(cfg)
    nominal_gain = m.actuator_gainprm.copy()
    kp0, kd0 = K.pd_gains(m)
    np.testing.assert_allclose(np.stack([kp0, kd0]), np.stack([C.KP, C.KD]))
    K.set_pd_gains(m, C.KP * 0.5, C.KD * 2.0)
    np.testing.assert_allclose(K.pd_gains(m)[0], C.KP * 0.5)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[:] = C.NEUTRAL + 0.01
    d.qvel[MV] = 0.05
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.actuator_force, 0.005 * C.KP - 0.1 * C.KD, atol=1e-9)
    # per-world batch arrays (n, nu, 10) are written the same way
    gain, bias = (
        np.repeat(m.actuator_gainprm[None], 3, 0),
        np.repeat(m.actuator_biasprm[None], 3, 0),
    )
    K.write_pd_gains(m.actuator_gaintype, gain, bias, np.ones((3, 1)) * C.KP, C.KD)
    np.testing.assert_allclose(gain[1], nominal_gain)
