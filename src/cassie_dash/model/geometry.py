"""Transcribed geometry of Cassie besides the body table: loop closures, colliders and sites.

All positions are in the named body's frame [m]. Right-leg values mirror the left ones as the
source does (lateral coordinate = z in hip-pitch and distal frames).

Collision set (the source's primitive colliders, nothing else, to keep every substep cheap):
pelvis sphere and hip-pitch capsules (collide with the floor only), shin, tarsus and foot
capsules per leg (collide with the floor and with the other leg, never with their own leg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cassie_dash.model.bodies import Vec3

#: Contact filtering bits: (contype, conaffinity). The floor has contype 0, conaffinity 15.
COLLIDE_BODY = (1, 0)  # pelvis and hips: floor only
COLLIDE_LEFT = (2, 4)  # left leg: floor and right leg
COLLIDE_RIGHT = (4, 2)  # right leg: floor and left leg
FLOOR_BITS = (0, 15)


@dataclass(frozen=True)
class Connect:
    """A ball-socket (connect) equality: ``anchor`` in ``body1`` meets ``body2`` at qpos0."""

    name: str
    body1: str
    body2: str
    anchor: Vec3


@dataclass(frozen=True)
class Collider:
    """A primitive collision geom: sphere (``pos``) or capsule (``fromto``), radius ``size``."""

    name: str
    body: str
    kind: str  # "sphere" | "capsule"
    size: float
    pos: Vec3 | None = None
    fromto: tuple[float, float, float, float, float, float] | None = None
    bits: tuple[int, int] = COLLIDE_BODY
    condim: int = 1
    friction: float = 1.0


#: The 4 loop closures. The compiler derives the body2 anchor at qpos0 (where the loops are
#: closed thanks to the knee/tarsus refs): achilles tip ~ (0.11943, -0.00866, -+0.00157) in the
#: heel-spring frame, plantar tip (0.05512, 0.006, +-0.01484) in the foot frame.
CONNECTS: tuple[Connect, ...] = tuple(
    Connect(f"{side}-{rod}-rod-eq", f"{side}-{rod}-rod", f"{side}-{end}", anchor)
    for side in ("left", "right")
    for rod, end, anchor in (
        ("plantar", "foot", (0.35012, 0.0, 0.0)),
        ("achilles", "heel-spring", (0.5012, 0.0, 0.0)),
    )
)

#: Foot capsule axis end points (toe, heel) in the foot frame (same on both feet).
FOOT_TOE: Vec3 = (-0.052821, 0.092622, 0.0)
FOOT_HEEL: Vec3 = (0.069746, -0.010224, 0.0)
#: Capsule centre (the ``*-foot`` site).
FOOT_CENTER: Vec3 = (0.0084625, 0.041199, 0.0)
#: Foot capsule radius [m].
FOOT_RADIUS = 0.02
#: Farthest point of the foot capsule from its centre, in any direction [m] (half the axis
#: plus the radius): a foot site at x is wholly behind a line at x + FOOT_REACH.
FOOT_REACH = 0.5 * math.dist(FOOT_TOE, FOOT_HEEL) + FOOT_RADIUS
#: IMU site on the pelvis.
IMU_POS: Vec3 = (0.03155, 0.0, -0.07996)


def _leg_colliders(side: str, s: float) -> tuple[Collider, ...]:
    """Colliders of one leg; ``s`` = +1 (left) or -1 (right) mirrors the lateral z."""
    bits = COLLIDE_LEFT if s > 0 else COLLIDE_RIGHT
    return (
        Collider(
            f"{side}-hip-pitch-col",
            f"{side}-hip-pitch",
            "capsule",
            0.08,
            fromto=(0.0, 0.0, -0.04 * s, 0.12, 0.0, -0.0355 * s),
        ),
        Collider(
            f"{side}-shin-col",
            f"{side}-shin",
            "capsule",
            0.04,
            fromto=(0.0, 0.0, 0.0, 0.43476, 0.02, 0.0),
            bits=bits,
        ),
        Collider(
            f"{side}-tarsus-col",
            f"{side}-tarsus",
            "capsule",
            0.04,
            fromto=(-0.01269, -0.03059, 0.00092 * s, 0.408, -0.04, 0.0),
            bits=bits,
        ),
        Collider(
            f"{side}-foot-col",
            f"{side}-foot",
            "capsule",
            FOOT_RADIUS,
            fromto=(*FOOT_TOE, *FOOT_HEEL),
            bits=bits,
        ),
    )


#: All collision geoms (9).
COLLIDERS: tuple[Collider, ...] = (
    Collider("pelvis-col", "cassie-pelvis", "sphere", 0.15, pos=(0.02, 0.0, 0.02)),
    *_leg_colliders("left", 1.0),
    *_leg_colliders("right", -1.0),
)

#: Sites: (name, body, pos).
SITES: tuple[tuple[str, str, Vec3], ...] = (
    ("imu", "cassie-pelvis", IMU_POS),
    *(
        (f"{side}-{what}", f"{side}-foot", pos)
        for side in ("left", "right")
        for what, pos in (("foot", FOOT_CENTER), ("toe", FOOT_TOE), ("heel", FOOT_HEEL))
    ),
)

#: Visual colours (rgba) by body-name keyword; first match wins.
VISUAL_RGBA: tuple[tuple[str, str], ...] = (
    ("pelvis", "0.20 0.22 0.26 1"),
    ("rod", "0.75 0.75 0.78 1"),
    ("spring", "0.85 0.55 0.15 1"),
    ("hip", "0.30 0.33 0.38 1"),
    ("knee", "0.30 0.33 0.38 1"),
    ("foot", "0.15 0.15 0.17 1"),
    ("", "0.55 0.58 0.62 1"),
)
