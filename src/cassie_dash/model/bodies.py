"""Transcribed kinematic and inertial table of Cassie (one row per body, kinematic-tree order).

Numbers come from the Cassie reference facts (cassie-mujoco-sim ``cassie.xml``); no XML or mesh
is reproduced. Body frames are oriented so that every hinge axis is the body z axis.

- ``pos``/``quat``: body frame in the parent frame [m], quaternion w x y z (compiled values).
- ``mass`` [kg], ``ipos`` CoM in the body frame [m], ``inertia`` = full inertia about the CoM in
  the body frame, ordered ixx iyy izz ixy ixz iyz [kg m^2] (MJCF ``fullinertia``).
- ``joint``: the body's joint (None for the pelvis, whose free joint is added by the builder, and
  for the welded knee-spring mass). Ranges and refs in degrees as given; ``ref`` sets qpos0
  (knee -45 deg, tarsus 58 deg) so that the kinematic loops are closed at qpos0.
- ``aabb``: bounding box (min, max) of the source's visual mesh in the body frame [m], used only
  to size the primitive visual stand-ins.

Only the pelvis and the left leg are transcribed; the right leg is their mirror image
(`mirror_body`), which reproduces the source's right leg exactly but for one number kept from
the source: hip-roll CoM y is +0.0001 on both sides (`RIGHT_EXCEPTIONS`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Joint:
    """One joint: hinge about body z, or ball. Angles in degrees as given; SI otherwise."""

    name: str
    kind: str = "hinge"
    range_deg: tuple[float, float] | None = None  # None: unlimited
    ref_deg: float = 0.0  # qpos0 of the joint (the angle at which the body frame is as given)
    stiffness: float = 0.0  # N m/rad, spring rest angle 0
    damping: float = 0.0  # N m s/rad
    armature: float = 0.0  # reflected rotor inertia, kg m^2


@dataclass(frozen=True)
class Body:
    """One body of the kinematic tree (see the module docstring for fields and units)."""

    name: str
    parent: str
    pos: Vec3
    quat: tuple[float, float, float, float]
    mass: float
    ipos: Vec3
    inertia: tuple[float, float, float, float, float, float]
    joint: Joint | None
    aabb: tuple[Vec3, Vec3]


#: The pelvis and the left leg, parents before children.
_PELVIS_AND_LEFT: tuple[Body, ...] = (
    Body(
        "cassie-pelvis",
        "world",
        pos=(0.0, 0.0, 1.01),
        quat=(1.0, 0.0, 0.0, 0.0),
        mass=10.33,
        ipos=(0.05066, 0.000346, 0.02841),
        inertia=(0.085821, 0.049222, 0.08626, 1.276e-05, -0.00016022, -0.000414),
        joint=None,
        aabb=((-0.12063, -0.20039, -0.10662), (0.16352, 0.20032, 0.16059)),
    ),
    Body(
        "left-hip-roll",
        "cassie-pelvis",
        pos=(0.021, 0.135, 0.0),
        quat=(0.7071067812, 0.0, 0.7071067812, 0.0),
        mass=1.82,
        ipos=(-0.01793, 0.0001, -0.04428),
        inertia=(0.003431, 0.003793, 0.002135, -6.65e-07, -0.00084, 3.99e-06),
        joint=Joint("left-hip-roll", range_deg=(-15.0, 22.5), damping=1.0, armature=0.038125),
        aabb=((-0.08603, -0.046751, -0.11678), (0.034759, 0.065473, -0.020336)),
    ),
    Body(
        "left-hip-yaw",
        "left-hip-roll",
        pos=(0.0, 0.0, -0.07),
        quat=(0.7071067812, 0.0, -0.7071067812, 0.0),
        mass=1.171,
        ipos=(0.0, -1e-05, -0.034277),
        inertia=(0.002443, 0.002803, 0.000842, -4e-08, 2.462e-07, -2.71e-08),
        joint=Joint("left-hip-yaw", range_deg=(-22.5, 22.5), damping=1.0, armature=0.038125),
        aabb=((-0.048658, -0.035041, -0.13854), (0.048658, 0.035113, -0.020334)),
    ),
    Body(
        "left-hip-pitch",
        "left-hip-yaw",
        pos=(0.0, 0.0, -0.09),
        quat=(-0.5, -0.5, -0.5, 0.5),
        mass=5.52,
        ipos=(0.05946, 5e-05, -0.03581),
        inertia=(0.010898, 0.029714, 0.030257, -0.0002669, -5.721e-05, 9.17e-06),
        joint=Joint("left-hip-pitch", range_deg=(-50.0, 80.0), damping=1.0, armature=0.09344),
        aabb=((-0.066368, -0.066948, -0.10616), (0.18608, 0.066738, 0.05286)),
    ),
    Body(
        "left-achilles-rod",
        "left-hip-pitch",
        pos=(0.0, 0.0, 0.045),
        quat=(0.9465141602, -0.01450650965, 0.04298104553, -0.3194575643),
        mass=0.1567,
        ipos=(0.24719, 0.0, 0.0),
        inertia=(3.754e-06, 0.004487, 0.004488, -3.74e-08, -1.61e-08, 0.0),
        joint=Joint("left-achilles-rod", kind="ball", damping=0.01),
        aabb=((-0.00952, -0.009533, -0.0063494), (0.51073, 0.009538, 0.0064122)),
    ),
    Body(
        "left-knee",
        "left-hip-pitch",
        pos=(0.12, 0.0, 0.0045),
        quat=(0.9238795325, 0.0, 0.0, -0.3826834324),
        mass=0.7578,
        ipos=(0.023, 0.03207, -0.002181),
        inertia=(0.001376, 0.0010335, 0.0021637, -0.00039744, -4.085e-05, -5.374e-05),
        joint=Joint(
            "left-knee", range_deg=(-164.0, -37.0), ref_deg=-45.0, damping=1.0, armature=0.09344
        ),
        aabb=((-0.048756, -0.048874, -0.0295), (0.084399, 0.095976, 0.0273)),
    ),
    Body(
        "left-knee-spring",
        "left-knee",
        pos=(0.06068, 0.08241, 0.0),
        quat=(1.0, 0.0, 0.0, 0.0),
        mass=0.186,
        ipos=(0.0836, 0.0034, 0.0),
        inertia=(5.215e-05, 0.00041205, 0.0003669, 6.87e-06, 0.0, 0.0),
        joint=None,
        aabb=((-3.1215e-06, -0.012543, -0.0378), (0.13961, 0.014299, 0.037803)),
    ),
    Body(
        "left-shin",
        "left-knee",
        pos=(0.06068, 0.04741, 0.0),
        quat=(1.0, 0.0, 0.0, 0.0),
        mass=0.577,
        ipos=(0.18338, 0.001169, 0.0002123),
        inertia=(0.00035939, 0.014728, 0.014707, -0.00020981, 2.266e-05, -1.2e-07),
        joint=Joint("left-shin", range_deg=(-20.0, 20.0), stiffness=1500.0, damping=0.1),
        aabb=((-0.024678, -0.026623, -0.037811), (0.45719, 0.042397, 0.037803)),
    ),
    Body(
        "left-tarsus",
        "left-shin",
        pos=(0.43476, 0.02, 0.0),
        quat=(0.8746196138, 0.0, 0.0, 0.4848097886),
        mass=0.782,
        ipos=(0.11046, -0.03058, -0.00131),
        inertia=(0.00039238, 0.013595, 0.013674, 0.00023651, -4.987e-05, -4.82e-06),
        joint=Joint("left-tarsus", range_deg=(50.0, 170.0), ref_deg=58.0, damping=0.1),
        aabb=((-0.025352, -0.063824, -0.027654), (0.42003, 0.024667, 0.026122)),
    ),
    Body(
        "left-heel-spring",
        "left-tarsus",
        pos=(-0.01269, -0.03059, 0.00092),
        quat=(0.2093548406, 0.01086057153, -0.03755583292, 0.9770579093),
        mass=0.126,
        ipos=(0.081, 0.0022, 0.0),
        inertia=(2.959e-05, 0.00022231, 0.0002007, 7.15e-06, -6e-07, 1e-07),
        joint=Joint("left-heel-spring", stiffness=1250.0),
        aabb=((8.2708e-07, -0.016027, -0.024997), (0.12477, 0.013399, 0.025003)),
    ),
    Body(
        "left-foot-crank",
        "left-tarsus",
        pos=(0.058, -0.034, 0.02275),
        quat=(1.0, 0.0, 0.0, 0.0),
        mass=0.1261,
        ipos=(0.00493, 2e-05, -0.00215),
        inertia=(2.6941e-05, 4.9621e-05, 6.3362e-05, -2.1e-09, -3.9623e-06, -1.09e-08),
        joint=Joint("left-foot-crank", range_deg=(-140.0, -30.0), damping=1.0),
        aabb=((-0.02143, -0.0219, -0.015815), (0.060941, 0.021767, 0.0099595)),
    ),
    Body(
        "left-plantar-rod",
        "left-foot-crank",
        pos=(0.055, 0.0, -0.00791),
        quat=(1.0, 0.0, 0.0, 0.0),
        mass=0.1186,
        ipos=(0.17792, 0.0, 0.0),
        inertia=(2.779e-06, 0.001774, 0.001775, -2.34e-08, -8.1e-09, 0.0),
        joint=Joint("left-plantar-rod"),
        aabb=((-0.0095219, -0.009527, -0.0063494), (0.35964, 0.0095658, 0.0063494)),
    ),
    Body(
        "left-foot",
        "left-tarsus",
        pos=(0.408, -0.04, 0.0),
        quat=(1.0, 0.0, 0.0, 0.0),
        mass=0.1498,
        ipos=(0.00474, 0.02748, -0.00014),
        inertia=(0.00017388, 0.00016793, 0.00033261, 0.00011814, 1.36e-06, -4e-07),
        joint=Joint("left-foot", range_deg=(-140.0, -30.0), damping=1.0, armature=0.01225),
        aabb=((-0.058707, -0.014118, -0.012), (0.088833, 0.11302, 0.015686)),
    ),
)

#: Frames whose lateral (y-reflection) axis is their y axis; in every frame below the hip yaw
#: (hip pitch and distal) the lateral axis is z, the hinge axis of the distal joints.
Y_LATERAL_FRAMES = frozenset({"cassie-pelvis", "left-hip-roll", "left-hip-yaw"})

#: Source values of the right leg that are not the mirror of the left: field -> value.
RIGHT_EXCEPTIONS: dict[str, dict[str, Vec3]] = {
    "right-hip-roll": {"ipos": (-0.01793, 0.0001, -0.04428)}
}


def _lateral_axis(frame: str) -> int:
    return 1 if frame in Y_LATERAL_FRAMES else 2


def _flip(v: Vec3, k: int) -> Vec3:
    out = [x + 0.0 for x in v]  # + 0.0 turns -0.0 into 0.0, so the XML reads as the source
    out[k] = -out[k] + 0.0
    return (out[0], out[1], out[2])


def _qmul(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def mirror_quat(q: tuple[float, ...], parent_axis: int, child_axis: int) -> tuple[float, ...]:
    """Child-in-parent rotation R -> S_p R S_c, S_k the reflection of axis k (a rotation again).

    S R S keeps w and the k-th vector component and negates the others; for different axes,
    S_p S_c is a half turn about the third axis, appended on the right."""
    w, *v = q
    v = [-x + 0.0 for x in v]
    v[parent_axis] = -v[parent_axis] + 0.0
    out: tuple[float, ...] = (w, *v)
    if parent_axis != child_axis:
        half_turn = [0.0, 0.0, 0.0, 0.0]
        half_turn[1 + 3 - parent_axis - child_axis] = 1.0
        out = _qmul(out, tuple(half_turn))
    return tuple(x + 0.0 for x in out)


def _mirror_inertia(inertia: tuple[float, ...], k: int) -> tuple[float, ...]:
    """Products of inertia that involve the reflected axis k change sign."""
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    sxy, sxz, syz = {0: (-1, -1, 1), 1: (-1, 1, -1), 2: (1, -1, -1)}[k]
    return (ixx, iyy, izz, sxy * ixy + 0.0, sxz * ixz + 0.0, syz * iyz + 0.0)


def mirror_body(b: Body) -> Body:
    """The right-leg counterpart of a left-leg body.

    Positions are negated along the parent frame's lateral axis, CoM and bounding box along the
    body's own; a hinge whose axis (body z) lies in the sagittal plane (hip roll, hip yaw) turns
    the other way, so its range and ref are negated; the distal hinges turn about the lateral
    axis and keep theirs."""

    def right(name: str) -> str:
        return name.replace("left-", "right-")

    kp, kc = _lateral_axis(b.parent), _lateral_axis(b.name)
    joint = b.joint
    if joint is not None:
        joint = replace(joint, name=right(joint.name))
        if joint.kind == "hinge" and kc != 2:
            rng = joint.range_deg
            joint = replace(
                joint,
                range_deg=None if rng is None else (-rng[1], -rng[0]),
                ref_deg=-joint.ref_deg + 0.0,
            )
    lo, hi = list(b.aabb[0]), list(b.aabb[1])
    lo[kc], hi[kc] = -b.aabb[1][kc] + 0.0, -b.aabb[0][kc] + 0.0
    body = Body(
        right(b.name),
        right(b.parent),
        pos=_flip(b.pos, kp),
        quat=mirror_quat(b.quat, kp, kc),  # type: ignore[arg-type]
        mass=b.mass,
        ipos=_flip(b.ipos, kc),
        inertia=_mirror_inertia(b.inertia, kc),  # type: ignore[arg-type]
        joint=joint,
        aabb=((lo[0], lo[1], lo[2]), (hi[0], hi[1], hi[2])),
    )
    return replace(body, **RIGHT_EXCEPTIONS.get(body.name, {}))


#: All 25 bodies, parents before children (pelvis, left leg, right leg).
BODIES: tuple[Body, ...] = _PELVIS_AND_LEFT + tuple(
    mirror_body(b) for b in _PELVIS_AND_LEFT if b.name.startswith("left-")
)

#: Bodies by name.
BODY_BY_NAME: dict[str, Body] = {b.name: b for b in BODIES}
