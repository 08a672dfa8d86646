"""Property tests of every reward and termination term on constructed states, and oracle tests
of the heading-frame math they rest on (vectorized against plain per-element formulas)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
import torch

from cassie_dash.model.constants import JOINT_TORQUE_LIMIT
from cassie_dash.tasks.state import TaskState, quat_dist, quat_mul, roll_pitch, rotate_inv, yaw_quat
from cassie_dash.tasks.terms import rewards as R
from cassie_dash.tasks.terms import terminations as T

from .helpers import constructed_state

G = torch.Generator().manual_seed(0)


def state(**fields) -> TaskState:
    """One upright world at heading 0 (tests/helpers.py) with `fields` replaced."""
    return replace(constructed_state(), **fields)


def axis_quat(axis: int, angle: float) -> torch.Tensor:
    """(1, 4) rotation by `angle` about world axis 0 (x), 1 (y) or 2 (z)."""
    q = [math.cos(angle / 2), 0.0, 0.0, 0.0]
    q[1 + axis] = math.sin(angle / 2)
    return torch.tensor([q])


def unit_quats(n: int) -> torch.Tensor:
    q = torch.randn(n, 4, generator=G)
    return q / q.norm(dim=-1, keepdim=True)


# --- the frame math -----------------------------------------------------------------------------
def test_quat_mul_matches_the_hamilton_product_element_by_element() -> None:
    a, b = unit_quats(16), unit_quats(16)
    out = quat_mul(a, b)
    for i in range(16):
        w1, x1, y1, z1 = a[i].tolist()
        w2, x2, y2, z2 = b[i].tolist()
        ref = [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
        assert out[i].tolist() == pytest.approx(ref, abs=1e-6)


def test_rotate_inv_is_the_transposed_rotation_matrix() -> None:
    q, v = unit_quats(16), torch.randn(16, 3, generator=G)
    out = rotate_inv(q, v)
    for i in range(16):
        w, x, y, z = q[i].tolist()
        m = [  # world <- body rotation matrix of q
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
        ref = [sum(m[r][c] * float(v[i, r]) for r in range(3)) for c in range(3)]  # m^T v
        assert out[i].tolist() == pytest.approx(ref, abs=1e-5)


def test_heading_frame_of_a_yawed_velocity() -> None:
    """A pelvis running 3 m/s along heading h reads (3, 0, 0) in the heading frame."""
    h = torch.tensor([0.0, 0.5, -2.0, math.pi])
    v = torch.stack([3 * torch.cos(h), 3 * torch.sin(h), torch.zeros(4)], dim=-1)
    expect = torch.tensor([[3.0, 0.0, 0.0]]).expand(4, 3)
    torch.testing.assert_close(rotate_inv(yaw_quat(h), v), expect, atol=1e-5, rtol=0)


def test_roll_pitch_of_known_rotations_and_yaw_leaves_them() -> None:
    for axis, angle in ((0, 0.3), (0, -1.0), (1, 0.4), (1, -0.7)):
        roll, pitch = roll_pitch(axis_quat(axis, angle))
        got = (float(roll), float(pitch))
        assert got == pytest.approx((angle, 0.0) if axis == 0 else (0.0, angle), abs=1e-6)
        yawed = quat_mul(axis_quat(2, 1.2), axis_quat(axis, angle))  # yaw first in ZYX
        assert (float(roll_pitch(yawed)[0]), float(roll_pitch(yawed)[1])) == pytest.approx(
            got, abs=1e-6
        )


def test_quat_dist_is_zero_for_equal_orientations_either_sign() -> None:
    q = unit_quats(8)
    assert quat_dist(q, q).abs().max() < 1e-6 and quat_dist(q, -q).abs().max() < 1e-6
    d = quat_dist(axis_quat(0, 0.0), axis_quat(0, math.pi))  # half a turn: the farthest
    assert float(d) == pytest.approx(1.0, abs=1e-6)


# --- running terms -------------------------------------------------------------------------------
def test_lateral_speed_is_the_sideways_speed_either_way() -> None:
    for vy in (-0.4, 0.0, 0.7):
        st = state(base_vel_h=torch.tensor([[2.0, vy, 0.3]]))
        assert float(R.lateral_speed(st)) == pytest.approx(abs(vy))


def test_pelvis_orientation_is_zero_upright_at_any_heading_and_grows_with_tilt() -> None:
    for h in (0.0, 1.0, -2.5):
        st = state(base_quat=yaw_quat(torch.tensor([h])), heading=torch.tensor([h]))
        assert float(R.pelvis_orientation(st)) == pytest.approx(0.0, abs=1e-6)
    tilts = [float(R.pelvis_orientation(state(base_quat=axis_quat(1, a)))) for a in (0.1, 0.3, 0.6)]
    assert 0 < tilts[0] < tilts[1] < tilts[2]
    # facing away from the commanded heading costs too
    assert float(R.pelvis_orientation(state(base_quat=axis_quat(2, 0.5)))) > 0


def test_foot_orientation_is_zero_at_the_reference_turned_to_the_heading() -> None:
    ref = torch.cat([axis_quat(1, 0.2), axis_quat(1, -0.1)])  # (2, 4) nominal foot quats
    h = torch.tensor([0.8])
    feet = quat_mul(yaw_quat(h)[:, None].expand(1, 2, 4), ref[None])
    st = state(foot_quat=feet, heading=h)
    assert float(R.foot_orientation(st, ref)) == pytest.approx(0.0, abs=1e-6)
    one_off = feet.clone()
    one_off[0, 1] = quat_mul(feet[0, 1][None], axis_quat(0, 0.4))[0]
    cost = float(R.foot_orientation(state(foot_quat=one_off, heading=h), ref))
    assert cost == pytest.approx(float(quat_dist(one_off[0, 1], feet[0, 1])), abs=1e-6) and cost > 0


def test_acceleration_action_change_and_motor_speed_are_mean_or_sum_magnitudes() -> None:
    st = state(base_acc=torch.tensor([[1.0, -2.0, 0.5]]))
    assert float(R.pelvis_acceleration(st)) == pytest.approx(3.5)
    a = torch.linspace(-1, 1, 10)[None]
    assert float(R.action_change(state(action=a, last_action=a.clone()))) == 0.0
    moved = state(action=a, last_action=a - torch.tensor([0.1, -0.3] * 5))
    assert float(R.action_change(moved)) == pytest.approx(0.2)
    qd = torch.tensor([[1.0, -1.0, 2.0, -2.0, 0.0, 3.0, -3.0, 0.0, 0.0, 4.0]])
    assert float(R.motor_speed(state(motor_vel=qd))) == pytest.approx(1.6)


def test_torque_is_the_mean_fraction_of_each_joints_limit() -> None:
    lim = torch.tensor(JOINT_TORQUE_LIMIT, dtype=torch.float32)[None]
    assert float(R.torque(state(torque=lim))) == pytest.approx(1.0)
    assert float(R.torque(state(torque=-lim))) == pytest.approx(1.0)  # either direction
    half = lim.clone()
    half[:, 5:] = 0.0  # one leg at its limits, the other idle
    assert float(R.torque(state(torque=half))) == pytest.approx(0.5)


def test_swing_force_and_stance_speed_take_the_whole_vector() -> None:
    """A swinging foot's load counts its friction too, |f| over all three axes; a stance foot's
    slide counts in every direction, sideways and vertical included."""
    force = torch.zeros(1, 2, 3)
    force[0, 0] = torch.tensor([30.0, -40.0, 0.0])  # |f| = 50 N, none of it vertical
    st = state(foot_force=force, swing=torch.tensor([[1.0, 0.0]]))
    assert float(R.swing_force(st, 0)) == pytest.approx(50.0)
    vel = torch.zeros(1, 2, 3)
    vel[0, 1] = torch.tensor([0.0, 0.3, -0.4])  # |v| = 0.5 m/s, none of it forward
    assert float(R.stance_speed(state(foot_vel=vel), 1)) == pytest.approx(0.5)


def test_swing_height_pays_only_a_swinging_foot_below_its_target() -> None:
    target = torch.tensor([0.2])

    def cost(z: float, swing: float) -> float:
        pos = torch.zeros(1, 2, 3)
        pos[0, 0, 2] = z
        return float(
            R.swing_height(state(foot_pos=pos, swing=torch.tensor([[swing, 0.0]])), 0, target)
        )

    assert cost(0.05, 1.0) == pytest.approx(0.15**2)
    assert cost(0.05, 0.5) == pytest.approx(0.5 * 0.15**2)
    assert cost(0.3, 1.0) == 0.0  # above the target: no cost
    assert cost(0.0, 0.0) == 0.0  # stance


def test_base_height_is_the_distance_to_the_target() -> None:
    for z in (0.7, 1.0, 1.2):
        st = state(base_pos=torch.tensor([[3.0, -1.0, z]]))
        assert float(R.base_height(st, 1.0)) == pytest.approx(abs(z - 1.0))


# --- standing terms ------------------------------------------------------------------------------
def feet_at(left: tuple[float, float], right: tuple[float, float]) -> torch.Tensor:
    pos = torch.zeros(1, 2, 3)
    pos[0, 0, :2], pos[0, 1, :2] = torch.tensor(left), torch.tensor(right)
    return pos


def test_stance_terms_read_the_feet_in_the_heading_frame() -> None:
    """Feet 0.3 m apart side by side: no width error at 0.3, level; the same pair turned with
    the heading costs the same, turned against it does not."""
    square = state(foot_pos=feet_at((0.0, 0.15), (0.0, -0.15)))
    assert float(R.stance_width(square, 0.3)) == pytest.approx(0.0, abs=1e-6)
    assert float(R.stance_width(square, 0.2)) == pytest.approx(0.1, abs=1e-6)
    assert float(R.stance_x(square)) == pytest.approx(0.0, abs=1e-6)
    crossed = state(foot_pos=feet_at((0.0, -0.1), (0.0, 0.1)))  # | |dy| - width |: the spacing
    assert float(R.stance_width(crossed, 0.3)) == pytest.approx(0.1, abs=1e-6)
    h = 0.7
    c, s = math.cos(h), math.sin(h)
    turned = feet_at((-s * 0.15, c * 0.15), (s * 0.15, -c * 0.15))
    st = state(foot_pos=turned, heading=torch.tensor([h]))
    assert float(R.stance_width(st, 0.3)) == pytest.approx(0.0, abs=1e-6)
    assert float(R.stance_x(st)) == pytest.approx(0.0, abs=1e-6)
    staggered = state(foot_pos=turned)  # the same feet, heading 0: one ahead of the other
    assert float(R.stance_x(staggered)) == pytest.approx(2 * s * 0.15, abs=1e-6)


def test_com_over_feet_feet_speed_and_contact() -> None:
    pos = feet_at((0.1, 0.15), (0.1, -0.15))
    over = state(foot_pos=pos, base_pos=torch.tensor([[0.1, 0.0, 1.0]]))
    assert float(R.com_over_feet(over)) == pytest.approx(0.0, abs=1e-6)
    behind = state(foot_pos=pos, base_pos=torch.tensor([[-0.2, 0.4, 1.0]]))
    assert float(R.com_over_feet(behind)) == pytest.approx(0.5, abs=1e-6)
    vel = torch.tensor([[[0.3, 0.4, 0.0], [0.0, 0.0, -1.0]]])
    assert float(R.feet_speed(state(foot_vel=vel))) == pytest.approx(1.5)
    for forces, unloaded in (((300.0, 300.0), 0), ((300.0, 5.0), 1), ((0.0, 0.0), 2)):
        assert float(R.feet_contact(constructed_state(foot_force=forces))) == unloaded


# --- terminations --------------------------------------------------------------------------------
def test_terminations_on_constructed_states() -> None:
    low = state(base_pos=torch.tensor([[0.0, 0.0, 0.4]]))
    assert bool(T.too_low(low, 0.55)) and not bool(T.too_low(constructed_state(), 0.55))
    tilts = ((0, 0.6, True), (0, -0.6, True), (1, 0.6, True), (1, -0.6, True), (0, 0.2, False))
    for axis, angle, out in (*tilts, (1, -0.2, False), (2, 2.5, False)):
        st = state(base_quat=axis_quat(axis, angle))
        assert bool(T.tilted(st, 30.0)) is out  # 0.6 rad = 34 deg; a yaw is not a tilt
    assert bool(T.nonfoot_contact(state(nonfoot_contact=torch.tensor([True]))))
    assert not bool(T.nonfinite(constructed_state()))
    assert bool(T.nonfinite(state(diverged=torch.tensor([True]))))
    assert bool(T.nonfinite(state(base_pos=torch.tensor([[float("nan"), 0.0, 1.0]]))))
    assert bool(T.nonfinite(state(base_pos=torch.tensor([[0.0, math.inf, 1.0]]))))
