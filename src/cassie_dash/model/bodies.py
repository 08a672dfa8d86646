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

The right leg mirrors the left: its lateral coordinate (y in pelvis/hip-roll/hip-yaw frames, z
below) is negated, with one exception kept from the source: hip-roll CoM y is +0.0001 on both
sides.
"""

from __future__ import annotations

from dataclasses import dataclass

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


#: All 25 bodies, parents before children (pelvis, left leg, right leg).
BODIES: tuple[Body, ...] = (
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
    Body(
        "right-hip-roll",
        "cassie-pelvis",
        pos=(0.021, -0.135, 0.0),
        quat=(0.7071067812, 0.0, 0.7071067812, 0.0),
        mass=1.82,
        ipos=(-0.01793, 0.0001, -0.04428),
        inertia=(0.003431, 0.003793, 0.002135, 6.65e-07, -0.00084, -3.99e-06),
        joint=Joint("right-hip-roll", range_deg=(-22.5, 15.0), damping=1.0, armature=0.038125),
        aabb=((-0.08603, -0.065473, -0.11678), (0.034759, 0.046751, -0.020336)),
    ),
    Body(
        "right-hip-yaw",
        "right-hip-roll",
        pos=(0.0, 0.0, -0.07),
        quat=(0.7071067812, 0.0, -0.7071067812, 0.0),
        mass=1.171,
        ipos=(0.0, 1e-05, -0.034277),
        inertia=(0.002443, 0.002803, 0.000842, 4e-08, 2.462e-07, 2.71e-08),
        joint=Joint("right-hip-yaw", range_deg=(-22.5, 22.5), damping=1.0, armature=0.038125),
        aabb=((-0.048658, -0.035113, -0.13854), (0.048658, 0.035041, -0.020334)),
    ),
    Body(
        "right-hip-pitch",
        "right-hip-yaw",
        pos=(0.0, 0.0, -0.09),
        quat=(-0.5, -0.5, -0.5, 0.5),
        mass=5.52,
        ipos=(0.05946, 5e-05, 0.03581),
        inertia=(0.010898, 0.029714, 0.030257, -0.0002669, 5.721e-05, -9.17e-06),
        joint=Joint("right-hip-pitch", range_deg=(-50.0, 80.0), damping=1.0, armature=0.09344),
        aabb=((-0.066368, -0.066948, -0.05286), (0.18608, 0.066738, 0.10616)),
    ),
    Body(
        "right-achilles-rod",
        "right-hip-pitch",
        pos=(0.0, 0.0, -0.045),
        quat=(0.9465141602, 0.01450650965, -0.04298104553, -0.3194575643),
        mass=0.1567,
        ipos=(0.24719, 0.0, 0.0),
        inertia=(3.754e-06, 0.004487, 0.004488, -3.74e-08, 1.61e-08, 0.0),
        joint=Joint("right-achilles-rod", kind="ball", damping=0.01),
        aabb=((-0.00952, -0.009533, -0.0064122), (0.51073, 0.009538, 0.0063494)),
    ),
    Body(
        "right-knee",
        "right-hip-pitch",
        pos=(0.12, 0.0, -0.0045),
        quat=(0.9238795325, 0.0, 0.0, -0.3826834324),
        mass=0.7578,
        ipos=(0.023, 0.03207, 0.002181),
        inertia=(0.001376, 0.0010335, 0.0021637, -0.00039744, 4.085e-05, 5.374e-05),
        joint=Joint(
            "right-knee", range_deg=(-164.0, -37.0), ref_deg=-45.0, damping=1.0, armature=0.09344
        ),
        aabb=((-0.048756, -0.048874, -0.0273), (0.084399, 0.095976, 0.0295)),
    ),
    Body(
        "right-knee-spring",
        "right-knee",
        pos=(0.06068, 0.08241, 0.0),
        quat=(1.0, 0.0, 0.0, 0.0),
        mass=0.186,
        ipos=(0.0836, 0.0034, 0.0),
        inertia=(5.215e-05, 0.00041205, 0.0003669, 6.87e-06, 0.0, 0.0),
        joint=None,
        aabb=((-3.1215e-06, -0.012543, -0.037803), (0.13961, 0.014299, 0.0378)),
    ),
    Body(
        "right-shin",
        "right-knee",
        pos=(0.06068, 0.04741, 0.0),
        quat=(1.0, 0.0, 0.0, 0.0),
        mass=0.577,
        ipos=(0.18338, 0.001169, -0.0002123),
        inertia=(0.00035939, 0.014728, 0.014707, -0.00020981, -2.266e-05, 1.2e-07),
        joint=Joint("right-shin", range_deg=(-20.0, 20.0), stiffness=1500.0, damping=0.1),
        aabb=((-0.024678, -0.026623, -0.037803), (0.45719, 0.042397, 0.037811)),
    ),
    Body(
        "right-tarsus",
        "right-shin",
        pos=(0.43476, 0.02, 0.0),
        quat=(0.8746196138, 0.0, 0.0, 0.4848097886),
        mass=0.782,
        ipos=(0.11046, -0.03058, 0.00131),
        inertia=(0.00039238, 0.013595, 0.013674, 0.00023651, 4.987e-05, 4.82e-06),
        joint=Joint("right-tarsus", range_deg=(50.0, 170.0), ref_deg=58.0, damping=0.1),
        aabb=((-0.025352, -0.063824, -0.026122), (0.42003, 0.024667, 0.027654)),
    ),
    Body(
        "right-heel-spring",
        "right-tarsus",
        pos=(-0.01269, -0.03059, -0.00092),
        quat=(0.2093548406, -0.01086057153, 0.03755583292, 0.9770579093),
        mass=0.126,
        ipos=(0.081, 0.0022, 0.0),
        inertia=(2.959e-05, 0.00022231, 0.0002007, 7.15e-06, 6e-07, -1e-07),
        joint=Joint("right-heel-spring", stiffness=1250.0),
        aabb=((8.2708e-07, -0.016027, -0.025003), (0.12477, 0.013399, 0.024997)),
    ),
    Body(
        "right-foot-crank",
        "right-tarsus",
        pos=(0.058, -0.034, -0.02275),
        quat=(1.0, 0.0, 0.0, 0.0),
        mass=0.1261,
        ipos=(0.00493, 2e-05, 0.00215),
        inertia=(2.6941e-05, 4.9621e-05, 6.3362e-05, -2.1e-09, 3.9623e-06, 1.09e-08),
        joint=Joint("right-foot-crank", range_deg=(-140.0, -30.0), damping=1.0),
        aabb=((-0.02143, -0.0219, -0.0099595), (0.060941, 0.021767, 0.015815)),
    ),
    Body(
        "right-plantar-rod",
        "right-foot-crank",
        pos=(0.055, 0.0, 0.00791),
        quat=(1.0, 0.0, 0.0, 0.0),
        mass=0.1186,
        ipos=(0.17792, 0.0, 0.0),
        inertia=(2.779e-06, 0.001774, 0.001775, -2.34e-08, 8.1e-09, 0.0),
        joint=Joint("right-plantar-rod"),
        aabb=((-0.0095219, -0.009527, -0.0063494), (0.35964, 0.0095658, 0.0063494)),
    ),
    Body(
        "right-foot",
        "right-tarsus",
        pos=(0.408, -0.04, 0.0),
        quat=(1.0, 0.0, 0.0, 0.0),
        mass=0.1498,
        ipos=(0.00474, 0.02748, 0.00014),
        inertia=(0.00017388, 0.00016793, 0.00033261, 0.00011814, -1.36e-06, 4e-07),
        joint=Joint("right-foot", range_deg=(-140.0, -30.0), damping=1.0, armature=0.01225),
        aabb=((-0.058707, -0.014118, -0.015686), (0.088833, 0.11302, 0.012)),
    ),
)

#: Bodies by name.
BODY_BY_NAME: dict[str, Body] = {b.name: b for b in BODIES}
