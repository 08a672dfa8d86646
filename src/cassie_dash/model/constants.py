"""Cassie robot constants: names, indices, drive limits, PD gains and nominal poses.

This is the contract the other layers import. All numbers are transcribed from the Cassie
reference facts (Agility Cassie as in the public cassie-mujoco-sim / roadrunner models); the
product never reads the facts file at run time.

Conventions
-----------
- Angles in rad, angular velocities in rad/s, torques in N m, masses in kg, lengths in m.
- "Joint side" means after the gearbox (what the joint sees); "motor side" means before it.
  joint torque = GEAR * motor torque, motor speed = GEAR * joint speed.
- Motor arrays are in `MOTOR_NAMES` order: the left leg's 5 motors, then the right leg's.
- The compiled model's actuators are in this order too and carry the same names, so
  ``data.ctrl[i]`` is the joint-side PD target of ``MOTOR_NAMES[i]``.
"""

from __future__ import annotations

import math

import numpy as np

#: Actuated joints, in control order (also the actuator names).
MOTOR_NAMES: tuple[str, ...] = (
    "left-hip-roll",
    "left-hip-yaw",
    "left-hip-pitch",
    "left-knee",
    "left-foot",
    "right-hip-roll",
    "right-hip-yaw",
    "right-hip-pitch",
    "right-knee",
    "right-foot",
)
#: Passive joints read by encoders on the robot (knee spring deflection and tarsus).
PASSIVE_NAMES: tuple[str, ...] = ("left-shin", "left-tarsus", "right-shin", "right-tarsus")
#: The two leaf-spring joints (knee spring = "shin", heel spring).
SPRING_NAMES: tuple[str, ...] = ("left-shin", "left-heel-spring", "right-shin", "right-heel-spring")

#: Name of the floating-base free joint (qpos[0:7] = x y z qw qx qy qz, qvel[0:6]).
FREEJOINT_NAME = "pelvis"
#: Name of the pelvis body (the floating base).
PELVIS_BODY = "cassie-pelvis"
#: Foot body names (left, right).
FOOT_BODIES: tuple[str, str] = ("left-foot", "right-foot")
#: Foot collision capsule geom names (left, right).
FOOT_GEOMS: tuple[str, str] = ("left-foot-col", "right-foot-col")
#: Name of the floor plane geom.
FLOOR_GEOM = "floor"
#: Name of the IMU site on the pelvis.
IMU_SITE = "imu"

#: qpos addresses of the motor joints (MOTOR_NAMES order).
MOTOR_QPOS_IDX: tuple[int, ...] = (7, 8, 9, 14, 20, 21, 22, 23, 28, 34)
#: qvel (dof) addresses of the motor joints (MOTOR_NAMES order).
MOTOR_QVEL_IDX: tuple[int, ...] = (6, 7, 8, 12, 18, 19, 20, 21, 25, 31)
#: qpos addresses of PASSIVE_NAMES (left shin, left tarsus, right shin, right tarsus).
PASSIVE_QPOS_IDX: tuple[int, ...] = (15, 16, 29, 30)
#: qvel addresses of PASSIVE_NAMES.
PASSIVE_QVEL_IDX: tuple[int, ...] = (13, 14, 26, 27)
#: Model sizes: generalized coordinates, dofs, actuators, equality constraints.
NQ, NV, NU, NEQ = 35, 32, 10, 4

#: Gear ratios (motor turns per joint turn), MOTOR_NAMES order.
GEAR: np.ndarray = np.array([25.0, 25.0, 16.0, 16.0, 50.0] * 2)
#: Peak motor torque, motor side [N m].
MOTOR_TORQUE_LIMIT: np.ndarray = np.array([4.5, 4.5, 12.2, 12.2, 0.9] * 2)
#: Peak torque, joint side [N m] (= GEAR * MOTOR_TORQUE_LIMIT: 112.5, 112.5, 195.2, 195.2, 45).
JOINT_TORQUE_LIMIT: np.ndarray = GEAR * MOTOR_TORQUE_LIMIT
#: Motor no-load speed [rpm], motor side.
NOLOAD_SPEED_RPM: np.ndarray = np.array([2900.0, 2900.0, 1300.0, 1300.0, 5500.0] * 2)
#: Motor no-load speed, joint side [rad/s] (= rpm * 2 pi / 60 / GEAR).
NOLOAD_SPEED_JOINT: np.ndarray = NOLOAD_SPEED_RPM * 2.0 * math.pi / 60.0 / GEAR

#: PD stiffness, joint side [N m/rad] (roadrunner gains).
KP: np.ndarray = np.array([80.0, 80.0, 110.0, 110.0, 50.0] * 2)
#: PD damping, joint side [N m s/rad] (roadrunner gains).
KD: np.ndarray = np.array([8.0, 8.0, 10.0, 10.0, 5.0] * 2)
#: Nominal motor targets [rad], mirror-symmetric (right hip roll = -left hip roll).
NEUTRAL: np.ndarray = np.array(
    [0.0045, 0.0, 0.4973, -1.1997, -1.5968, -0.0045, 0.0, 0.4973, -1.1997, -1.5968]
)

#: Standing pose (35-vector) with NEUTRAL motor angles, springs at 0 and all four loops closed
#: exactly; the pelvis height puts the lowest foot-capsule point on the floor (z = 0).
NOMINAL_QPOS: np.ndarray = np.array(
    [0.0, 0.0, 1.0081412, 1.0, 0.0, 0.0, 0.0]
    + [0.0045, 0.0, 0.4973, 0.97867565, -0.016403737, 0.017786126, -0.20398172]
    + [-1.1997, 0.0, 1.4211465, 0.0, -1.4888121, 1.4704114, -1.5968]
    + [-0.0045, 0.0, 0.4973, 0.9788055, 0.0038611974, -0.015170751, -0.20419289]
    + [-1.1997, 0.0, 1.4211465, 0.0, -1.4888121, 1.4704114, -1.5968]
)
#: Pelvis height of NOMINAL_QPOS [m] (unloaded springs, feet just touching the floor).
NOMINAL_PELVIS_HEIGHT = 1.0081412

#: Total robot mass [kg] (pelvis 10.33 + 2 x 11.491 per leg).
TOTAL_MASS = 33.312

#: Knee-spring ("shin") stiffness [N m/rad] of the original model (roadrunner uses 2500).
SHIN_STIFFNESS = 1500.0
#: Heel-spring stiffness [N m/rad].
HEEL_STIFFNESS = 1250.0
#: Equality (loop) and contact solref: time constant [s], damping ratio.
SOLREF = (0.005, 1.0)

#: Foot capsule radius and segment length [m].
FOOT_RADIUS = 0.02
FOOT_SEGMENT = 0.16

#: Loop relation with springs at 0: tarsus ~= slope * knee + intercept [rad] (+-0.0056 rad).
TARSUS_KNEE_SLOPE = -0.98892
TARSUS_KNEE_INTERCEPT = 0.235689

#: Sensor names (``model.sensor(name).adr/.dim`` to read them).
MOTOR_POS_SENSORS: tuple[str, ...] = tuple(f"{n}-pos" for n in MOTOR_NAMES)
MOTOR_VEL_SENSORS: tuple[str, ...] = tuple(f"{n}-vel" for n in MOTOR_NAMES)
PASSIVE_POS_SENSORS: tuple[str, ...] = tuple(f"{n}-pos" for n in PASSIVE_NAMES)
PASSIVE_VEL_SENSORS: tuple[str, ...] = tuple(f"{n}-vel" for n in PASSIVE_NAMES)
#: Pelvis sensors: pelvis body-frame origin position [m] and orientation (w x y z), its linear
#: velocity in the world frame [m/s]; gyro [rad/s] and accelerometer [m/s^2] at the IMU site,
#: in the site (= pelvis) frame. No noise in the model (the task adds it).
PELVIS_SENSORS: tuple[str, ...] = (
    "pelvis-pos",
    "pelvis-quat",
    "pelvis-linvel",
    "pelvis-gyro",
    "pelvis-accel",
)
#: Foot sensors. The foot joint's own sensors are ``left-foot-pos``/``-vel`` (motor pattern),
#: so the foot-site (capsule centre) world position [m] / linear velocity [m/s] are named
#: ``-xpos``/``-linvel``; ``-quat`` is the foot body orientation (w x y z, world).
FOOT_XPOS_SENSORS: tuple[str, str] = ("left-foot-xpos", "right-foot-xpos")
FOOT_LINVEL_SENSORS: tuple[str, str] = ("left-foot-linvel", "right-foot-linvel")
FOOT_QUAT_SENSORS: tuple[str, str] = ("left-foot-quat", "right-foot-quat")
#: Net floor-on-foot contact force, world frame [N] (z > 0 when loaded).
FOOT_FORCE_SENSORS: tuple[str, str] = ("left-foot-force", "right-foot-force")
#: Number of foot-floor contacts.
FOOT_FOUND_SENSORS: tuple[str, str] = ("left-foot-found", "right-foot-found")
#: Number of contacts of anything with the floor.
FLOOR_CONTACTS_SENSOR = "floor-contacts"
