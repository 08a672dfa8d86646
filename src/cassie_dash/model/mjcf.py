"""MJCF builder for Cassie with primitive geometry, in-model PD drives and the 100 m track.

The MJCF is generated from the Python constants of this package (``bodies``, ``geometry``,
``constants``); it reads no file. Layout: a free joint ``pelvis`` (qpos[0:7], qvel[0:6]) and the
source's joint order, so nq 35, nv 32, nu 10, neq 4 and the index constants hold.

Drives (PD at the physics rate, inside the model)
-------------------------------------------------
One actuator per motor, named like its joint, in ``MOTOR_NAMES`` order. ``ctrl`` is the
joint-side target angle [rad] (clamped to the joint range). The actuators act with gear 1, so
**``data.actuator_force`` is the joint-side torque [N m]**; the motor-side torque is
``actuator_force / GEAR`` (see ``kinematics.motor_torque``). Gear 1 is forced by the in-model
torque-speed limit below: a MuJoCo position input is compared with the actuator length
(gear * q), so a joint-side ``ctrl`` and a motor-side ``actuator_force`` cannot coexist.
Both drive variants use the same convention.

- ``torque_speed_limit=False``: a ``general`` actuator, gain ``kp``, bias ``-kp q - kd qdot``,
  force clamped to +-JOINT_TORQUE_LIMIT: tau = clip(kp (ctrl - q) - kd qdot, +-limit).
- ``torque_speed_limit=True`` (default): a ``dcmotor`` actuator (MuJoCo >= 3.7) with its on-board
  PD controller (``input="pos"``, gains kp, kd), ``saturation`` = the joint torque limit and a
  nominal point (voltage 1, stall torque 2*limit, no-load speed NOLOAD_SPEED_JOINT). The driver
  compensates back-EMF, so the commanded PD torque is delivered exactly until the drive voltage
  saturates; then tau = 2*limit*(1 - w/w0). Where torque and speed have the same sign (motoring)
  and |w| < w0 this equals the facts' limit clip(2 tmax (1 - |w|/wmax), 0, tmax) exactly
  (tested to 1e-9). Deviation, by the physics of a DC motor: when braking (torque opposing the
  motion) the full limit is available, where the cassie-mujoco-sim formula is symmetric; and
  above the no-load speed back-EMF brakes the joint (up to the limit) where the formula gives 0.
  MuJoCo Warp support of ``dcmotor`` was not checked; build with ``torque_speed_limit=False``
  there if it is missing.

The two variants keep kp/kd in different parameter slots (dcmotor: gainprm[4], gainprm[6];
general: gainprm[0], -biasprm[1], -biasprm[2]). Change gains at run time (randomization) only
through ``kinematics.set_pd_gains`` / ``write_pd_gains``, which handle both.

Joint damping 1 N m s/rad stays on the motor joints as in the source XML (joint friction, applied
implicitly by the Euler integrator); the PD kd comes on top of it (roadrunner instead overwrites
the dof damping with kd).

Actuator delay: ``delay_steps = k > 0`` gives each actuator a ``k``-sample ctrl history
(``nsample = k``, ``delay = k * timestep``): the PD *target* seen at step n is the ctrl of step
n - k (the torque itself is computed from the current state, so this delays the setpoint, not
the torque as cassie-mujoco-sim does). The history is zero after ``mj_resetData``; call
``kinematics.init_ctrl_history`` after every reset to fill it with the initial targets.

Contact sensors: ``<side>-foot-force`` is the net force between the foot capsule and the floor
in the world frame, the force of the floor on the foot (z > 0, ~ m g when standing; x, y are
the friction). ``<side>-foot-found`` and ``floor-contacts`` count contacts (non-foot floor
contacts = floor-contacts - both foot counts).

Deviations from the source model: free joint instead of 3 slides + ball (same qpos layout);
primitive visuals sized from mesh bounding boxes; Newton solver with 6 iterations (source: PGS
50; measured: at most 4 used in a stand and a fall, same trajectory as 100); drives as above;
sensors renamed/added (see ``constants``; the foot-site sensors are ``-xpos``/``-linvel``
because ``left-foot-pos``/``-vel`` are the foot motor's joint sensors). Masses, inertias,
joints, loops, colliders and contact parameters are as in the facts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from cassie_dash.model import constants as C
from cassie_dash.model import scene
from cassie_dash.model.bodies import BODIES, Body
from cassie_dash.model.geometry import COLLIDERS, CONNECTS, SITES, VISUAL_RGBA

_SOLVERS = ("Newton", "CG", "PGS")


def _f(x: float) -> str:
    """Shortest exact float text."""
    return repr(float(x)).removesuffix(".0") if float(x).is_integer() else repr(float(x))


def _v(xs: Sequence[float]) -> str:
    return " ".join(_f(x) for x in xs)


@dataclass(frozen=True)
class ModelConfig:
    """Build options of the Cassie model (validated on construction)."""

    timestep: float = 0.0005
    """Physics step [s]; 0.0005 s is the robot's 2 kHz PD rate (evaluation, search, dash);
    training steps 25/12 ms (480 Hz, docs/TRAINING.md). Range (0, 0.005]."""
    shin_stiffness: float = C.SHIN_STIFFNESS
    """Knee leaf-spring ("shin" joint) stiffness [N m/rad]; roadrunner uses 2500. (0, 1e5]."""
    heel_stiffness: float = C.HEEL_STIFFNESS
    """Heel leaf-spring stiffness [N m/rad]. Range (0, 1e5]."""
    kp: tuple[float, ...] = field(default_factory=lambda: tuple(C.KP.tolist()))
    """PD stiffness per motor, joint side [N m/rad], MOTOR_NAMES order. Each in [0, 1e5]."""
    kd: tuple[float, ...] = field(default_factory=lambda: tuple(C.KD.tolist()))
    """PD damping per motor, joint side [N m s/rad], MOTOR_NAMES order. Each in [0, 1e4]."""
    neutral: tuple[float, ...] = field(default_factory=lambda: tuple(C.NEUTRAL.tolist()))
    """Motor targets at zero action [rad] (the task adds the policy's action to them; the
    ``home`` keyframe ctrl); each inside its joint range."""
    delay_steps: int = 0
    """Delay of the PD target in physics steps (0: none). Range 0..100."""
    gravity: float = 9.81
    """Gravity magnitude [m/s^2] along -z (roadrunner: 9.80665). Range [0, 20]."""
    solver: str = "Newton"
    """Constraint solver: "Newton", "CG" or "PGS"."""
    iterations: int = 6
    """Maximum solver iterations. Range 1..1000."""
    ls_iterations: int = 6
    """Maximum line-search iterations (Newton/CG). Range 1..1000."""
    torque_speed_limit: bool = True
    """Model the motor torque-speed limit (dcmotor drive) instead of a static torque clamp."""
    scene: bool = True
    """Include the 100 m track (textures, markings); False gives a plain floor plane."""

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "neutral"):
            value = getattr(self, name)
            try:
                vec = tuple(float(x) for x in value)
            except TypeError as err:
                raise ValueError(f"{name}={value!r}: expected 10 numbers") from err
            if len(vec) != C.NU:
                raise ValueError(f"{name}={value!r}: expected {C.NU} values, got {len(vec)}")
            object.__setattr__(self, name, vec)
        _check_range("timestep", self.timestep, 0.0, 0.005, lo_open=True)
        _check_range("shin_stiffness", self.shin_stiffness, 0.0, 1e5, lo_open=True)
        _check_range("heel_stiffness", self.heel_stiffness, 0.0, 1e5, lo_open=True)
        for i, (kp, kd) in enumerate(zip(self.kp, self.kd, strict=True)):
            _check_range(f"kp[{i}]", kp, 0.0, 1e5)
            _check_range(f"kd[{i}]", kd, 0.0, 1e4)
        for i, (q, (lo, hi)) in enumerate(zip(self.neutral, motor_ranges(), strict=True)):
            _check_range(f"neutral[{i}] ({C.MOTOR_NAMES[i]})", q, lo, hi)
        _check_int("delay_steps", self.delay_steps, 0, 100)
        _check_range("gravity", self.gravity, 0.0, 20.0)
        if self.solver not in _SOLVERS:
            raise ValueError(f"solver={self.solver!r}: allowed {_SOLVERS}")
        _check_int("iterations", self.iterations, 1, 1000)
        _check_int("ls_iterations", self.ls_iterations, 1, 1000)
        for name in ("torque_speed_limit", "scene"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}={getattr(self, name)!r}: expected a bool")


def _check_range(name: str, x: object, lo: float, hi: float, lo_open: bool = False) -> None:
    ok = isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
    if not ok or not ((lo < x) if lo_open else (lo <= x)) or not x <= hi:  # type: ignore[operator]
        bracket = "(" if lo_open else "["
        raise ValueError(f"{name}={x!r}: allowed range {bracket}{lo}, {hi}]")


def _check_int(name: str, x: object, lo: int, hi: int) -> None:
    if not isinstance(x, int) or isinstance(x, bool) or not lo <= x <= hi:
        raise ValueError(f"{name}={x!r}: allowed integers {lo}..{hi}")


def _joint_of(name: str) -> Body:
    return next(b for b in BODIES if b.joint is not None and b.joint.name == name)


def motor_ranges() -> tuple[tuple[float, float], ...]:
    """Joint ranges [rad] of the motors, MOTOR_NAMES order (also the ctrl ranges)."""
    out = []
    for name in C.MOTOR_NAMES:
        rng = _joint_of(name).joint.range_deg  # type: ignore[union-attr]
        assert rng is not None
        out.append((math.radians(rng[0]), math.radians(rng[1])))
    return tuple(out)


def _joint_xml(body: Body, cfg: ModelConfig) -> str:
    j = body.joint
    if j is None:
        return ""
    if j.kind == "ball":
        return f'<joint name="{j.name}" type="ball" damping="{_f(j.damping)}"/>'
    stiffness = j.stiffness
    if j.name.endswith("-shin"):
        stiffness = cfg.shin_stiffness
    elif j.name.endswith("-heel-spring"):
        stiffness = cfg.heel_stiffness
    attrs = [f'name="{j.name}" type="hinge" axis="0 0 1"']
    if j.range_deg is not None:
        attrs.append(f'range="{_v(math.radians(a) for a in j.range_deg)}"')
    if j.ref_deg:
        attrs.append(f'ref="{_f(math.radians(j.ref_deg))}"')
    for key, val in (("stiffness", stiffness), ("damping", j.damping), ("armature", j.armature)):
        if val:
            attrs.append(f'{key}="{_f(val)}"')
    return f"<joint {' '.join(attrs)}/>"


def _visual_xml(body: Body) -> str:
    """Primitive stand-in for the mesh: a box, or a capsule for rod-like bounding boxes."""
    lo, hi = np.array(body.aabb[0]), np.array(body.aabb[1])
    half, centre = 0.5 * (hi - lo), 0.5 * (hi + lo)
    rgba = next(c for key, c in VISUAL_RGBA if key in body.name)
    ax = int(np.argmax(half))
    others = [i for i in range(3) if i != ax]
    if half[ax] > 6.0 * max(half[others]):
        r = float(np.mean(half[others]))
        e = np.zeros(3)
        e[ax] = half[ax] - r
        ends = np.concatenate([centre - e, centre + e])
        shape = f'type="capsule" size="{r:.5g}" fromto="{_v(np.round(ends, 6))}"'
    else:
        shape = f'type="box" size="{_v(np.round(half, 6))}" pos="{_v(np.round(centre, 6))}"'
    return f'<geom name="{body.name}-vis" class="visual" {shape} rgba="{rgba}"/>'


def _body_xml(body: Body, cfg: ModelConfig, children: dict[str, list[Body]]) -> str:
    parts = [f'<body name="{body.name}" pos="{_v(body.pos)}" quat="{_v(body.quat)}">']
    if body.parent == "world":
        parts.append(f'<freejoint name="{C.FREEJOINT_NAME}"/>')
        parts.append(scene.camera_xml())
    parts.append(
        f'<inertial pos="{_v(body.ipos)}" mass="{_f(body.mass)}" fullinertia="{_v(body.inertia)}"/>'
    )
    parts.append(_joint_xml(body, cfg))
    parts.append(_visual_xml(body))
    for c in (c for c in COLLIDERS if c.body == body.name):
        where = f'pos="{_v(c.pos)}"' if c.pos is not None else f'fromto="{_v(c.fromto)}"'  # type: ignore[arg-type]
        parts.append(
            f'<geom name="{c.name}" class="collision" type="{c.kind}" size="{_f(c.size)}" '
            f'{where} contype="{c.bits[0]}" conaffinity="{c.bits[1]}" condim="{c.condim}" '
            f'friction="{_f(c.friction)} 0.005 0.0001"/>'
        )
    for name, _, pos in (s for s in SITES if s[1] == body.name):
        parts.append(f'<site name="{name}" pos="{_v(pos)}" size="0.01"/>')
    parts.extend(_body_xml(ch, cfg, children) for ch in children.get(body.name, []))
    parts.append("</body>")
    return "\n".join(p for p in parts if p)


def _actuator_xml(cfg: ModelConfig) -> str:
    out = []
    hist = ""
    if cfg.delay_steps:
        hist = f' nsample="{cfg.delay_steps}" delay="{_f(cfg.delay_steps * cfg.timestep)}"'
    for i, (name, (lo, hi)) in enumerate(zip(C.MOTOR_NAMES, motor_ranges(), strict=True)):
        tlim, kp, kd = float(C.JOINT_TORQUE_LIMIT[i]), cfg.kp[i], cfg.kd[i]
        common = (
            f'name="{name}" joint="{name}" gear="1" ctrllimited="true" '
            f'ctrlrange="{_f(lo)} {_f(hi)}"{hist}'
        )
        if cfg.torque_speed_limit:
            w0 = float(C.NOLOAD_SPEED_JOINT[i])
            out.append(
                f'<dcmotor {common} input="pos" nominal="1 {_f(2 * tlim)} {_f(w0)}" '
                f'saturation="{_f(tlim)} 0 0" controller="{_f(kp)} 0 {_f(kd)} 0 0 1"/>'
            )
        else:
            out.append(
                f'<general {common} forcelimited="true" forcerange="{_f(-tlim)} {_f(tlim)}" '
                f'gaintype="fixed" gainprm="{_f(kp)}" biastype="affine" '
                f'biasprm="0 {_f(-kp)} {_f(-kd)}"/>'
            )
    return "<actuator>\n" + "\n".join(out) + "\n</actuator>"


def _sensor_xml() -> str:
    pel = f'objtype="xbody" objname="{C.PELVIS_BODY}"'
    out = [
        f'<framepos name="pelvis-pos" {pel}/>',
        f'<framequat name="pelvis-quat" {pel}/>',
        f'<framelinvel name="pelvis-linvel" {pel}/>',
        f'<gyro name="pelvis-gyro" site="{C.IMU_SITE}"/>',
        f'<accelerometer name="pelvis-accel" site="{C.IMU_SITE}"/>',
    ]
    for name in C.MOTOR_NAMES + C.PASSIVE_NAMES:
        out.append(f'<jointpos name="{name}-pos" joint="{name}"/>')
        out.append(f'<jointvel name="{name}-vel" joint="{name}"/>')
    for side, geom in zip(("left", "right"), C.FOOT_GEOMS, strict=True):
        site = f'objtype="site" objname="{side}-foot"'
        out += [
            f'<framepos name="{side}-foot-xpos" {site}/>',
            f'<framelinvel name="{side}-foot-linvel" {site}/>',
            f'<framequat name="{side}-foot-quat" objtype="xbody" objname="{side}-foot"/>',
            f'<contact name="{side}-foot-force" geom1="{C.FLOOR_GEOM}" geom2="{geom}" '
            'data="force" reduce="netforce"/>',
            f'<contact name="{side}-foot-found" geom1="{geom}" geom2="{C.FLOOR_GEOM}" '
            'data="found"/>',
        ]
    out.append(f'<contact name="{C.FLOOR_CONTACTS_SENSOR}" geom2="{C.FLOOR_GEOM}" data="found"/>')
    for name in C.MOTOR_NAMES:  # joint-side drive torque (the actuators have gear 1)
        out.append(f'<actuatorfrc name="{name}-torque" actuator="{name}"/>')
    return "<sensor>\n" + "\n".join(out) + "\n</sensor>"


def build_xml(cfg: ModelConfig | None = None) -> str:
    """Return the MJCF text of the Cassie model (robot + floor/track) for ``cfg``."""
    cfg = cfg if cfg is not None else ModelConfig()
    children: dict[str, list[Body]] = {}
    for b in BODIES:
        children.setdefault(b.parent, []).append(b)
    cone = 'cone="pyramidal" jacobian="auto" integrator="Euler"'
    parts = [
        '<mujoco model="cassie">',
        '<compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        # arena: a fall uses ~40 kB; 1 MB leaves ample room and keeps worlds small (default 16 MB)
        '<size memory="1M"/>',
        f'<option timestep="{_f(cfg.timestep)}" gravity="0 0 {_f(-cfg.gravity)}" '
        f'solver="{cfg.solver}" iterations="{cfg.iterations}" '
        f'ls_iterations="{cfg.ls_iterations}" {cone}/>',
        scene.assets_xml(cfg.scene),
        "<default>",
        '<geom contype="0" conaffinity="0" condim="1" solref="0.005 1"/>',
        '<equality solref="0.005 1"/>',
        '<default class="visual"><geom group="2" contype="0" conaffinity="0"/></default>',
        '<default class="collision"><geom group="3" rgba="0.9 0.3 0.3 0.4"/></default>',
        '<default class="marking"><geom group="1" contype="0" conaffinity="0"/></default>',
        "</default>",
        "<worldbody>",
        scene.floor_xml(cfg.scene),
        *(_body_xml(b, cfg, children) for b in children["world"]),
        "</worldbody>",
        "<equality>",
        *(
            f'<connect name="{c.name}" body1="{c.body1}" body2="{c.body2}" '
            f'anchor="{_v(c.anchor)}" solref="{_v(C.SOLREF)}"/>'
            for c in CONNECTS
        ),
        "</equality>",
        _actuator_xml(cfg),
        _sensor_xml(),
        "<keyframe>",
        f'<key name="home" qpos="{_v(C.NOMINAL_QPOS)}" ctrl="{_v(cfg.neutral)}"/>',
        "</keyframe>",
        "</mujoco>",
    ]
    return "\n".join(p for p in parts if p) + "\n"


def load_model(cfg: ModelConfig | None = None) -> mujoco.MjModel:
    """Compile the Cassie model for ``cfg``."""
    return mujoco.MjModel.from_xml_string(build_xml(cfg))
