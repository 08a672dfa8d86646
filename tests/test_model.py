"""Tests of the Cassie model layer: structure, facts, loops, drives, sensors, contact, falls."""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from cassie_dash.model import constants as C
from cassie_dash.model import kinematics as K
from cassie_dash.model.mjcf import ModelConfig, build_xml, load_model, motor_ranges

FACTS_PATH = Path(__file__).resolve().parents[1].parent / "shared/reference/cassie_facts.json"
MQ, MV = list(C.MOTOR_QPOS_IDX), list(C.MOTOR_QVEL_IDX)


@pytest.fixture(scope="module")
def facts() -> dict:
    if not FACTS_PATH.is_file():
        pytest.skip(f"reference facts not found at {FACTS_PATH}")
    return json.loads(FACTS_PATH.read_text())


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model()


@pytest.fixture(scope="module")
def plain() -> mujoco.MjModel:
    """Static torque clamp (general actuators), no track."""
    return load_model(ModelConfig(torque_speed_limit=False, scene=False))


def _quat_close(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    return min(np.abs(a - b).max(), np.abs(a + b).max()) < tol


def _inertia_tensor(diag: np.ndarray, iquat: np.ndarray) -> np.ndarray:
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(iquat, dtype=float))
    rot = rot.reshape(3, 3)
    return rot @ np.diag(diag) @ rot.T


def _full(i6: list[float]) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = i6
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


# --- structure -------------------------------------------------------------------------------


def test_sizes_and_names(model: mujoco.MjModel) -> None:
    assert (model.nq, model.nv, model.nu, model.neq) == (C.NQ, C.NV, C.NU, C.NEQ)
    assert model.nbody == 26
    assert model.joint(C.FREEJOINT_NAME).type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert tuple(model.actuator(i).name for i in range(model.nu)) == C.MOTOR_NAMES
    for i, name in enumerate(C.MOTOR_NAMES):
        assert model.actuator_trnid[i, 0] == model.joint(name).id


def test_index_constants(model: mujoco.MjModel) -> None:
    qadr = [int(model.joint(n).qposadr[0]) for n in C.MOTOR_NAMES]
    vadr = [int(model.joint(n).dofadr[0]) for n in C.MOTOR_NAMES]
    assert tuple(qadr) == C.MOTOR_QPOS_IDX and tuple(vadr) == C.MOTOR_QVEL_IDX
    assert tuple(int(model.joint(n).qposadr[0]) for n in C.PASSIVE_NAMES) == C.PASSIVE_QPOS_IDX
    assert tuple(int(model.joint(n).dofadr[0]) for n in C.PASSIVE_NAMES) == C.PASSIVE_QVEL_IDX


def test_index_constants_match_facts(facts: dict) -> None:
    ctl = facts["control"]
    assert list(C.MOTOR_NAMES) == ctl["actuated_order"]
    assert list(C.MOTOR_QPOS_IDX) == ctl["motor_position_inds (qpos)"]
    assert list(C.MOTOR_QVEL_IDX) == ctl["motor_velocity_inds (qvel)"]
    passive_key = "joint_position_inds (qpos: L shin, L tarsus, R shin, R tarsus)"
    assert list(C.PASSIVE_QPOS_IDX) == ctl[passive_key]
    assert list(C.PASSIVE_QVEL_IDX) == ctl["joint_velocity_inds (qvel)"]
    np.testing.assert_allclose(C.KP, ctl["kp (joint side, Nm/rad)"])
    np.testing.assert_allclose(C.KD, ctl["kd (joint side, Nm s/rad)"])
    np.testing.assert_allclose(
        C.NEUTRAL, ctl["offset_mj_cassiesim_py (reset_qpos[motor inds], rad)"]
    )
    np.testing.assert_allclose(C.JOINT_TORQUE_LIMIT, ctl["output_torque_limit_joint_Nm"])
    acts = {a["name"]: a for a in facts["actuators"]}
    for i, n in enumerate(C.MOTOR_NAMES):
        assert C.GEAR[i] == acts[n]["gear"]
        assert C.MOTOR_TORQUE_LIMIT[i] == pytest.approx(acts[n]["ctrlrange_motor_Nm"][1])
        assert C.NOLOAD_SPEED_JOINT[i] == pytest.approx(acts[n]["max_noload_speed_joint_rad_s"])
    nominal = facts["derived"]["nominal_closed_loop_qpos"]["qpos"]
    np.testing.assert_allclose(C.NOMINAL_QPOS, nominal, atol=0)


def test_total_mass(model: mujoco.MjModel) -> None:
    assert model.body_subtreemass[0] == pytest.approx(C.TOTAL_MASS, rel=1e-3)
    assert model.body_subtreemass[0] == pytest.approx(33.312, abs=1e-9)


# --- facts: bodies, joints, loops ---------------------------------------------------------------


def test_bodies_match_facts(model: mujoco.MjModel, facts: dict) -> None:
    for fb in facts["bodies"]:
        b = model.body(fb["name"])
        assert model.body(int(b.parentid[0])).name == fb["parent"]
        inert = fb["inertial"]
        np.testing.assert_allclose(b.pos, fb["compiled"]["pos"], atol=1e-12)
        assert _quat_close(b.quat, np.array(fb["compiled"]["quat_wxyz"]), 1e-9), fb["name"]
        assert b.mass[0] == pytest.approx(inert["mass"], abs=1e-12)
        np.testing.assert_allclose(b.ipos, inert["compiled_ipos"], atol=1e-12)
        tensor = _inertia_tensor(b.inertia, b.iquat)
        np.testing.assert_allclose(tensor, _full(inert["as_given"]["fullinertia"]), atol=1e-9)
        ref = _inertia_tensor(np.array(inert["compiled_diaginertia"]), inert["compiled_iquat_wxyz"])
        np.testing.assert_allclose(tensor, ref, atol=1e-9)
        principal = np.sort(inert["compiled_diaginertia"])
        np.testing.assert_allclose(np.sort(b.inertia), principal, rtol=1e-7)


def test_joints_match_facts(model: mujoco.MjModel, facts: dict) -> None:
    for fj in facts["joints"]:
        if fj["xml_name"] is None:
            continue
        j = model.joint(fj["xml_name"])
        assert j.type[0] == {"hinge": 3, "ball": 1}[fj["type"]]
        adr, dof = int(j.qposadr[0]), int(j.dofadr[0])
        assert (adr, dof) == (fj["qpos_adr"], fj["dof_adr"])
        qpos0 = model.qpos0[adr : adr + len(fj["qpos0"])]
        np.testing.assert_allclose(qpos0, fj["qpos0"], atol=1e-9)
        assert bool(j.limited[0]) == fj["limited"]
        if fj["limited"]:
            np.testing.assert_allclose(j.range, fj["range_rad"], atol=1e-9)
        assert j.stiffness[0] == pytest.approx(fj["stiffness"])
        assert model.dof_damping[dof] == pytest.approx(fj["damping"])
        assert model.dof_armature[dof] == pytest.approx(fj["armature"])
        np.testing.assert_allclose(j.axis, [0, 0, 1])


def test_loops_match_facts(model: mujoco.MjModel, facts: dict) -> None:
    for fe in facts["equality"]:
        e = model.eq(fe["name"])
        assert e.type[0] == mujoco.mjtEq.mjEQ_CONNECT
        assert model.body(int(e.obj1id[0])).name == fe["body1"]
        assert model.body(int(e.obj2id[0])).name == fe["body2"]
        np.testing.assert_allclose(e.data[0:3], fe["anchor_body1_frame"], atol=1e-12)
        anchor2 = fe["anchor_body2_frame_compiled_at_qpos0"]
        np.testing.assert_allclose(e.data[3:6], anchor2, atol=1e-7)
        np.testing.assert_allclose(e.solref, fe["solref"])
        np.testing.assert_allclose(e.solimp, fe["solimp"])


def test_collision_geoms_match_facts(model: mujoco.MjModel, facts: dict) -> None:
    colliders = [
        g for g in range(model.ngeom) if model.geom_contype[g] or model.geom_conaffinity[g]
    ]
    assert len(colliders) == len(facts["collision"]["geoms"]) + 1  # + floor
    for fg in facts["collision"]["geoms"]:
        body = model.body(fg["body"]).id
        match = [g for g in colliders if model.geom_bodyid[g] == body]
        assert len(match) == 1, fg["body"]
        g = match[0]
        bits = (model.geom_contype[g], model.geom_conaffinity[g])
        assert bits == (fg["contype"], fg["conaffinity"])
        np.testing.assert_allclose(model.geom_size[g, :2], fg["compiled_size"][:2], atol=1e-8)
        np.testing.assert_allclose(model.geom_pos[g], fg["compiled_pos"], atol=1e-8)
        assert model.geom_condim[g] == fg["condim"], fg["body"]  # legs touch frictionless
        np.testing.assert_allclose(model.geom_friction[g], fg["friction"])
        np.testing.assert_allclose(model.geom_solref[g], fg["solref"])
        np.testing.assert_allclose(model.geom_solimp[g], fg["solimp"])
    floor = facts["collision"]["floor"]
    assert model.geom(C.FLOOR_GEOM).condim[0] == floor["condim"] == 3
    data = mujoco.MjData(model)  # foot-floor contacts take the floor's condim 3 (the max)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    feet = {model.geom(n).id for n in C.FOOT_GEOMS}
    dims = [int(c.dim) for c in data.contact if feet & {int(c.geom1), int(c.geom2)}]
    assert len(dims) >= 2 and set(dims) == {3}
    for name in C.FOOT_GEOMS:
        g = model.geom(name)
        assert g.friction[0] == 1.0
        np.testing.assert_allclose(g.solref, C.SOLREF)
        assert g.size[0] == C.FOOT_RADIUS and 2 * g.size[1] == pytest.approx(C.FOOT_SEGMENT, 1e-6)
    for g in range(model.ngeom):  # every visual stand-in is collision-free
        if model.geom(g).name.endswith("-vis"):
            assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0


def test_collision_filtering(model: mujoco.MjModel) -> None:
    def pair(a: str, b: str) -> bool:
        ga, gb = model.geom(a).id, model.geom(b).id
        ta, aa = model.geom_contype[ga], model.geom_conaffinity[ga]
        tb, ab = model.geom_contype[gb], model.geom_conaffinity[gb]
        return bool((ta & ab) or (tb & aa))

    assert pair("left-shin-col", "right-tarsus-col") and pair("left-foot-col", "right-foot-col")
    assert not pair("left-shin-col", "left-foot-col")
    assert not pair("pelvis-col", "left-shin-col")
    for g in ("pelvis-col", "left-hip-pitch-col", "left-foot-col", "right-tarsus-col"):
        assert pair(g, C.FLOOR_GEOM)


def test_nominal_pose_closed_and_on_floor(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    data.qpos[:] = C.NOMINAL_QPOS
    mujoco.mj_forward(model, data)
    assert np.abs(K.connect_residuals(model, data)).max() < 1e-4
    assert data.qpos[2] == pytest.approx(1.008, abs=3e-3)
    assert abs(K.lowest_foot_z(model, data)) < 1e-5
    # the solver reproduces the pose from the motor angles alone
    np.testing.assert_allclose(K.standing_qpos(model), C.NOMINAL_QPOS, atol=1e-6)
    # connects also close exactly at qpos0 (compiler anchors)
    mujoco.mj_resetData(model, data)
    mujoco.mj_kinematics(model, data)
    assert np.abs(K.connect_residuals(model, data)).max() < 1e-12


def test_tarsus_knee_relation(plain: mujoco.MjModel) -> None:
    data = mujoco.MjData(plain)
    lo, hi = motor_ranges()[3]
    for knee in np.linspace(lo, hi, 12):
        q = C.NOMINAL_QPOS.copy()
        q[MQ[3]] = q[MQ[8]] = knee
        q = K.close_loops(plain, q)
        data.qpos[:] = q
        mujoco.mj_kinematics(plain, data)
        assert np.abs(K.connect_residuals(plain, data)).max() < 1e-9
        for t in (C.PASSIVE_QPOS_IDX[1], C.PASSIVE_QPOS_IDX[3]):
            expect = C.TARSUS_KNEE_SLOPE * knee + C.TARSUS_KNEE_INTERCEPT
            assert q[t] == pytest.approx(expect, abs=0.01)


def test_tarsus_follows_knee_dynamically() -> None:
    """Pelvis held in the air (no gravity): drive the knees, the loop drags the tarsus along."""
    m = load_model(ModelConfig(gravity=0.0, scene=False))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[3] = d.ctrl[8] = -1.7
    for _ in range(1500):
        d.qpos[:7], d.qvel[:6] = C.NOMINAL_QPOS[:7], 0.0
        mujoco.mj_step(m, d)
    knee = d.qpos[MQ[3]]
    assert knee == pytest.approx(-1.7, abs=0.02)
    tarsus = d.qpos[C.PASSIVE_QPOS_IDX[1]]
    assert tarsus == pytest.approx(C.TARSUS_KNEE_SLOPE * knee + C.TARSUS_KNEE_INTERCEPT, abs=0.01)


def test_spring_stiffness_default_and_configurable(model: mujoco.MjModel) -> None:
    def k(m: mujoco.MjModel, n: str) -> float:
        return float(m.joint(n).stiffness[0])

    assert [k(model, n) for n in C.SPRING_NAMES] == [1500.0, 1250.0, 1500.0, 1250.0]
    m2 = load_model(ModelConfig(shin_stiffness=2500.0, heel_stiffness=900.0, scene=False))
    assert [k(m2, n) for n in C.SPRING_NAMES] == [2500.0, 900.0, 2500.0, 900.0]
    K.set_spring_stiffness(m2, 1500.0, 1250.0)
    assert [k(m2, n) for n in C.SPRING_NAMES] == [1500.0, 1250.0, 1500.0, 1250.0]


# --- config ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("timestep", 0.0),
        ("timestep", 0.1),
        ("shin_stiffness", -1.0),
        ("heel_stiffness", float("nan")),
        ("kp", (1.0, 2.0)),
        ("kd", tuple([-1.0] * 10)),
        ("neutral", tuple([5.0] * 10)),
        ("delay_steps", -1),
        ("delay_steps", 2.5),
        ("gravity", -9.81),
        ("solver", "Foo"),
        ("iterations", 0),
        ("ls_iterations", 10_000),
        ("torque_speed_limit", "yes"),
        ("scene", 1),
    ],
)
def test_bad_config_raises(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        ModelConfig(**{field: value})  # type: ignore[arg-type]


def test_config_compiles_and_xml_is_self_contained() -> None:
    cfg = ModelConfig(timestep=0.001, solver="PGS", iterations=20, gravity=9.80665, scene=False)
    xml = build_xml(cfg)
    assert "<mesh" not in xml and "file=" not in xml and "shared" not in xml
    m = mujoco.MjModel.from_xml_string(xml)
    assert m.opt.timestep == 0.001 and m.opt.solver == mujoco.mjtSolver.mjSOL_PGS
    assert m.opt.gravity[2] == -9.80665 and m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL


# --- sensors, scene, contact, falls ------------------------------------------------------------


def test_sensors(model: mujoco.MjModel) -> None:
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, 0)
    mujoco.mj_forward(model, d)

    def s(name: str) -> np.ndarray:
        return d.sensor(name).data

    np.testing.assert_allclose(s("pelvis-pos"), d.qpos[:3])
    np.testing.assert_allclose(s("pelvis-quat"), d.qpos[3:7])
    assert s("pelvis-gyro").size == 3 and s("pelvis-accel").size == 3
    assert s("pelvis-linvel").size == 3
    for i, n in enumerate(C.MOTOR_NAMES):
        assert s(f"{n}-pos")[0] == d.qpos[MQ[i]] and s(f"{n}-vel")[0] == d.qvel[MV[i]]
    for i, n in enumerate(C.PASSIVE_NAMES):
        assert s(f"{n}-pos")[0] == d.qpos[C.PASSIVE_QPOS_IDX[i]]
    dims = {3: C.FOOT_XPOS_SENSORS + C.FOOT_LINVEL_SENSORS + C.FOOT_FORCE_SENSORS}
    dims |= {4: C.FOOT_QUAT_SENSORS, 1: C.FOOT_FOUND_SENSORS}
    for dim, names in dims.items():
        assert all(model.sensor(n).dim[0] == dim for n in names)
    np.testing.assert_allclose(s("left-foot-xpos"), d.site_xpos[model.site("left-foot").id])
    for site in ("imu", "left-toe", "left-heel", "right-toe", "right-heel", "right-foot"):
        model.site(site)
    assert s(C.FLOOR_CONTACTS_SENSOR)[0] == 2 == s("left-foot-found")[0] + s("right-foot-found")[0]
    assert np.all(model.sensor_noise == 0)
    d.ctrl[:] = C.NEUTRAL + 0.2  # off-target, so the drives push
    mujoco.mj_forward(model, d)
    torques = np.array([s(f"{n}-torque")[0] for n in C.MOTOR_NAMES])
    np.testing.assert_allclose(torques, d.actuator_force)
    assert np.abs(torques).min() > 0


def test_scene_and_camera(model: mujoco.MjModel, plain: mujoco.MjModel) -> None:
    assert model.geom("start-line").pos[0] == 0.0 and model.geom("finish-line").pos[0] == 100.0
    floor = model.geom(C.FLOOR_GEOM)
    assert floor.type[0] == mujoco.mjtGeom.mjGEOM_PLANE
    assert floor.pos[0] - floor.size[0] <= -10 and floor.pos[0] + floor.size[0] >= 130
    for g in range(model.ngeom):
        if model.geom_bodyid[g] == 0 and g != floor.id:
            assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
    cam = model.camera("track")
    assert cam.mode[0] == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    plain.geom(C.FLOOR_GEOM)
    with pytest.raises(KeyError):
        plain.geom("finish-line")


def _harness_stand(cfg: ModelConfig, seconds: float) -> tuple[mujoco.MjModel, mujoco.MjData, dict]:
    """Stiff PD at NEUTRAL plus a torque-only pelvis attitude harness (no vertical support)."""
    m = load_model(cfg)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    pelvis = m.body(C.PELVIS_BODY).id
    rotvec, log = np.zeros(3), {"fz": [], "found": [], "floor": []}
    n = int(seconds / m.opt.timestep)
    for k in range(n):
        mujoco.mju_quat2Vel(rotvec, d.qpos[3:7], 1.0)
        omega = d.xmat[pelvis].reshape(3, 3) @ d.qvel[3:6]
        d.xfrc_applied[pelvis, 3:6] = -200.0 * rotvec - 20.0 * omega
        mujoco.mj_step(m, d)
        if k >= 3 * n // 4:
            log["fz"].append(sum(d.sensor(s).data[2] for s in C.FOOT_FORCE_SENSORS))
            log["found"].append(sum(d.sensor(s).data[0] for s in C.FOOT_FOUND_SENSORS))
            log["floor"].append(d.sensor(C.FLOOR_CONTACTS_SENSOR).data[0])
    return m, d, log


def test_standing_contact_force_equals_weight() -> None:
    cfg = ModelConfig(kp=tuple(C.KP * 10), kd=tuple(C.KD * math.sqrt(10)), scene=False)
    m, d, log = _harness_stand(cfg, 2.0)
    weight = C.TOTAL_MASS * cfg.gravity
    assert np.mean(log["fz"]) == pytest.approx(weight, rel=0.03)
    assert d.qpos[2] == pytest.approx(0.961, abs=0.01)  # facts: 0.96125 with shin k 1500
    assert np.all(np.array(log["found"]) >= 2) and log["found"] == log["floor"]
    assert not any(w.number for w in d.warning)
    assert np.abs(K.connect_residuals(m, d)).max() < 5e-3  # soft achilles stretch ~2.7 mm


def test_drop_from_nominal() -> None:
    m = load_model(ModelConfig(scene=False))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    np.testing.assert_allclose(d.ctrl, C.NEUTRAL)
    z = []
    for _ in range(int(2.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
        z.append(d.qpos[2])
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    assert not any(w.number for w in d.warning)
    assert min(z) < 0.5 < C.NOMINAL_PELVIS_HEIGHT  # pure PD cannot balance: it falls
    assert z[-1] > 0.1  # and lands on its pelvis collider, not through the floor


def test_right_leg_is_the_mirror_of_the_left_at_qpos0():
    """The derived right leg (bodies.mirror_body) places every body at the reflection y -> -y of
    its left counterpart, with the same mass and principal inertia (world frame, qpos0)."""
    from cassie_dash.model.bodies import BODIES, mirror_quat

    m = load_model()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    lefts = [b.name for b in BODIES if b.name.startswith("left-")]
    assert len(lefts) == 12
    for name in lefts:
        left, right = m.body(name), m.body(name.replace("left-", "right-"))
        assert d.xpos[right.id] == pytest.approx(d.xpos[left.id] * [1, -1, 1], abs=1e-9)
        assert m.body_mass[right.id] == m.body_mass[left.id]
        assert sorted(m.body_inertia[right.id]) == pytest.approx(sorted(m.body_inertia[left.id]))
    q = (0.9465141602, -0.01450650965, 0.04298104553, -0.3194575643)
    for kp, kc in ((1, 1), (1, 2), (2, 2)):  # S_p (S_p R S_c) S_c = R
        twice = mirror_quat(mirror_quat(q, kp, kc), kp, kc)
        assert min(np.abs(np.subtract(twice, q)).max(), np.abs(np.add(twice, q)).max()) < 1e-12


def test_foot_reach_is_the_built_foot_capsules_reach(model: mujoco.MjModel) -> None:
    """The dash's start-line rule uses FOOT_REACH: the built capsule's half length + radius."""
    from cassie_dash.model.geometry import FOOT_REACH

    for name in C.FOOT_GEOMS:
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
        assert pytest.approx(model.geom_size[g, 0] + model.geom_size[g, 1], abs=1e-6) == FOOT_REACH


def test_mirrored_state_is_the_reflected_robot() -> None:
    """Oracle for model.mirror: from an asymmetric, moving state (loops closed by the
    simulation), the mirrored qpos / qvel put every body (achilles rods included) at the
    reflection y -> -y of its counterpart, moving as the reflection does, loops still closed."""
    import torch

    from cassie_dash.model.mirror import mirror_qpos, mirror_qvel

    m = load_model()
    d = mujoco.MjData(m)
    d.qpos[:] = C.NOMINAL_QPOS
    offsets = np.array([0.1, -0.05, 0.2, -0.3, 0.1, 0.0, 0.05, -0.1, 0.2, -0.2])
    for k in range(300):  # 0.15 s of an asymmetric swing, then read the state mid-motion
        d.ctrl[:] = C.NEUTRAL + offsets * math.sin(0.02 * k)
        mujoco.mj_step(m, d)
    q, v = d.qpos.copy(), d.qvel.copy()
    dm = mujoco.MjData(m)
    dm.qpos[:] = mirror_qpos(torch.from_numpy(q)).numpy()
    dm.qvel[:] = mirror_qvel(torch.from_numpy(v)).numpy()
    mujoco.mj_forward(m, d)
    mujoco.mj_forward(m, dm)

    def twin(name: str) -> str:
        if name.startswith("left-"):
            return name.replace("left-", "right-")
        return name.replace("right-", "left-")

    lin, ang = np.array([1.0, -1.0, 1.0]), np.array([-1.0, 1.0, -1.0])
    vel, vel_m = np.zeros(6), np.zeros(6)
    for b in range(1, m.nbody):
        name = m.body(b).name
        other = m.body(twin(name)).id
        assert dm.xpos[other] == pytest.approx(d.xpos[b] * lin, abs=1e-6), name
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
        mujoco.mj_objectVelocity(m, dm, mujoco.mjtObj.mjOBJ_BODY, other, vel_m, 0)
        # at the body frame's origin (MuJoCo gives it at the centre of mass, which need not
        # be mirror-symmetric, e.g. the pelvis's)
        at_origin = vel[3:] + np.cross(vel[:3], d.xpos[b] - d.xipos[b])
        at_origin_m = vel_m[3:] + np.cross(vel_m[:3], dm.xpos[other] - dm.xipos[other])
        assert at_origin_m == pytest.approx(at_origin * lin, abs=1e-5), name
        assert vel_m[:3] == pytest.approx(vel[:3] * ang, abs=1e-5), name

    def loop_gaps(data: mujoco.MjData) -> np.ndarray:  # the closed loops' residuals (soft)
        eq = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        return np.sort(np.abs(data.efc_pos[eq]))

    assert loop_gaps(dm) == pytest.approx(loop_gaps(d), abs=1e-6)  # as closed as the original
    assert np.abs(v).max() > 0.1  # it was moving
