"""Tasks: registry smoke, observation layout, reward-term properties, sampling, mirror, NaN."""

from __future__ import annotations

import math
import re
from dataclasses import replace

import pytest
import torch

from cassie_dash.gait import clock
from cassie_dash.model.constants import NOMINAL_QPOS
from cassie_dash.model.mirror import mirror_qpos, mirror_qvel
from cassie_dash.sim.randomize import RandomizationConfig
from cassie_dash.tasks import registry
from cassie_dash.tasks.env import NoiseConfig
from cassie_dash.tasks.manager import RewardManager, TermWeight
from cassie_dash.tasks.run import RunTask, RunTaskConfig
from cassie_dash.tasks.stand import StandTask, StandTaskConfig
from cassie_dash.tasks.terms import observations as O
from cassie_dash.tasks.terms import rewards as R

from .helpers import constructed_state


@pytest.mark.parametrize("name", registry.names())
def test_every_registered_task_steps(name: str) -> None:
    spec = registry.get(name)
    env = registry.make(name, replace(spec.config_cls(), num_envs=4, nthread=1))
    obs = env.get_observations()
    assert obs["policy"].shape == (4, env.obs_dim)
    for _ in range(5):
        obs, rew, dones, extras = env.step(torch.zeros(4, 10))
    assert rew.shape == (4,) and dones.shape == (4,)
    assert "time_outs" in extras and "log" in extras
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all()
    assert ((rew >= 0) & (rew <= 1)).all()


def test_unknown_task() -> None:
    with pytest.raises(ValueError, match="unknown task"):
        registry.get("fly")


def test_run_observation_layout() -> None:
    env = RunTask(RunTaskConfig(num_envs=2, nthread=1))
    layout = env.obs_layout()
    assert [n for n, _ in layout][:2] == ["pelvis_quat_h", "pelvis_gyro"]
    assert sum(d for _, d in layout) == env.obs_dim == 40
    o = env.get_observations()["policy"]
    assert o.shape == (2, 40)
    # the task block: clock (sin, cos), ratio, freq, speed
    assert torch.allclose(o[:, 35:37].norm(dim=-1), torch.ones(2), atol=1e-5)
    assert torch.equal(o[:, 37], env.ratio) and torch.equal(o[:, 39], env.speed_cmd)
    assert torch.equal(o[:, 38], env.freq) and not torch.equal(env.freq, env.ratio)


def test_observation_blocks_hold_their_named_fields() -> None:
    """Split by their layouts, the actor's robot state and the critic's privileged block give
    back the state fields they are named after (each filled with its own values)."""

    st = constructed_state(vx=0.7, foot_vel=(0.1, 0.2), foot_force=(30.0, 60.0), swing=(1, 0))
    fields = ("gyro", "motor_pos", "motor_vel", "passive_pos", "passive_vel", "foot_pos")
    for i, name in enumerate(fields):
        x = getattr(st, name)
        x.copy_(torch.arange(x.numel(), dtype=torch.float32).view_as(x) + 100.0 * (i + 1))
    names = [n for n, _ in O.ROBOT_STATE_LAYOUT]
    blocks = O.robot_state(st).split([d for _, d in O.ROBOT_STATE_LAYOUT], dim=-1)
    values = [st.base_quat_h, st.gyro, *(getattr(st, f) for f in fields[1:5])]
    want = dict(zip(names, values, strict=True))
    for name, block in zip(names, blocks, strict=True):
        assert torch.equal(block, want[name]), name
    blocks = O.privileged(st).split([d for _, d in O.PRIVILEGED_LAYOUT], dim=-1)
    want = {
        "base_vel_h": st.base_vel_h, "base_height": st.base_pos[:, 2:3],
        "foot_force": st.foot_force.flatten(1) / 300.0, "foot_vel": st.foot_vel.flatten(1),
        "foot_height": st.foot_pos[:, :, 2], "swing": st.swing,
    }  # fmt: skip
    for (name, _), block in zip(O.PRIVILEGED_LAYOUT, blocks, strict=True):
        assert torch.equal(block, want[name]), name


def test_the_privileged_mirror_swaps_the_feet() -> None:
    """Oracle: mirroring the critic's privileged block of a state equals the block of the
    mirrored state, built by hand (y negated, left and right feet swapped)."""

    def state(sign: float, feet: list[int]):
        st = constructed_state(vx=0.7, swing=(1.0, 0.25))
        st.base_vel_h[0, 1] = sign * 0.3
        force = torch.tensor([[10.0, 20.0, 300.0], [5.0, -7.0, 100.0]])
        vel = torch.tensor([[0.5, 0.1, -0.2], [-0.4, -0.3, 0.6]])
        height = torch.tensor([0.12, 0.03])
        flip = torch.tensor([1.0, sign, 1.0])
        st.foot_force[0] = force[feet] * flip
        st.foot_vel[0] = vel[feet] * flip
        st.foot_pos[0, :, 2] = height[feet]
        st.swing[0] = torch.tensor([1.0, 0.25])[feet]
        return st

    mirrored = O.mirror_privileged(O.privileged(state(1.0, [0, 1])))
    assert torch.allclose(mirrored, O.privileged(state(-1.0, [1, 0])))


def test_bad_config_values() -> None:
    with pytest.raises(ValueError, match="speed_range"):
        RunTaskConfig(speed_range=(-1.0, 5.0))
    with pytest.raises(ValueError, match="ratio_range"):
        RunTaskConfig(ratio_range=(0.0, 1.2))
    with pytest.raises(ValueError, match="freq_range"):
        RunTaskConfig(freq_range=(-1.0, 2.0))
    with pytest.raises(ValueError, match="num_envs"):
        RunTaskConfig(num_envs=0)
    with pytest.raises(ValueError, match="curriculum_settle_s=-1"):
        RunTaskConfig(curriculum_settle_s=-1.0)
    for name, bad in (
        ("curriculum_start", -1.0),
        ("curriculum_step", 0.0),
        ("curriculum_error", -0.1),
    ):
        with pytest.raises(ValueError, match=rf"{name}={bad}: allowed range \["):
            RunTaskConfig(**{name: bad})
    with pytest.raises(ValueError, match="unknown reward term"):
        RunTask(RunTaskConfig(num_envs=1, nthread=1, weights={"speed": TermWeight(1.0, 1.0)}))
    # each refusal names the value and its allowed range; NaN is refused everywhere
    with pytest.raises(ValueError, match=r"ratio_offset=5.0: allowed range \[0, 2\]"):
        RunTaskConfig(ratio_offset=5.0)
    with pytest.raises(ValueError, match=r"resample_prob=-0.1: allowed range \[0, 1\]"):
        RunTaskConfig(resample_prob=-0.1)
    for bad in (float("nan"), math.inf, 0.0):  # NaN / inf kappa: NaN swing indicators
        with pytest.raises(ValueError, match=rf"kappa={bad}: allowed range \(0, inf\)"):
            RunTaskConfig(kappa=bad)
    with pytest.raises(ValueError, match=r"noise.gyro=nan: allowed range \[0.0, 10.0\]"):
        RunTaskConfig(noise=NoiseConfig(gyro=float("nan")))  # would zero the actor's gyro


@pytest.mark.parametrize(("task", "cfg"), [(RunTask, RunTaskConfig), (StandTask, StandTaskConfig)])
def test_unknown_reward_terms_are_refused_before_a_simulator_is_built(
    task: type, cfg: type, monkeypatch: pytest.MonkeyPatch
) -> None:
    def no_sim(*args: object) -> None:
        raise AssertionError("a simulator was built for weights that are refused")

    monkeypatch.setattr("cassie_dash.sim.cpu.CpuSim", no_sim)
    with pytest.raises(ValueError, match=r"unknown reward term\(s\) \['speed'\]"):
        task(cfg(num_envs=1, nthread=1, weights={"speed": TermWeight(1.0, 1.0)}))


def test_actions_of_the_wrong_shape_are_refused_before_anything_moves() -> None:
    """One action per world: a (10,) or (1, 10) action is not broadcast to every world, and
    a refused call leaves the worlds, the clock and the episode counters as they were (a later
    valid step works)."""
    env = RunTask(RunTaskConfig(num_envs=4, nthread=1))
    time, phase = env.sim.read().time.clone(), env.phase.clone()
    for shape in ((10,), (1, 10), (3, 10), (4, 9)):
        with pytest.raises(ValueError, match=re.escape(f"actions of shape {shape}: want (4, 10)")):
            env.step(torch.zeros(shape))
    assert torch.equal(env.sim.read().time, time) and torch.equal(env.phase, phase)
    assert not env.episode_length_buf.any() and env.action.shape == (4, 10)
    _, rew, _, _ = env.step(torch.zeros(4, 10))
    assert rew.shape == (4,)


def test_command_sampling_bounds() -> None:
    cfg = RunTaskConfig(num_envs=256, nthread=2, curriculum=False)
    env = RunTask(cfg)
    from cassie_dash.gait.schedule import HandTuned

    r0, f0 = HandTuned()(env.speed_cmd)
    assert (env.speed_cmd >= 0).all() and (env.speed_cmd <= 5).all()
    assert env.speed_cmd.max() > 4.0  # the full range is used
    assert ((env.ratio - r0).abs() <= 0.2 + 1e-6).all()
    assert ((env.freq - f0).abs() <= 0.625 + 1e-6).all()
    assert (env.ratio >= 0.05).all() and (env.ratio <= 0.95).all()
    assert (env.freq >= 0.5).all() and (env.freq <= 3.0).all()
    zero = (env.speed_cmd == 0).float().mean()  # zero_speed_prob 0.1 of 256 draws
    assert 0.03 < zero < 0.2
    # ratio and freq are drawn independently within their box (not along its diagonal)
    offsets = torch.stack([env.ratio - r0, env.freq - f0])
    assert abs(float(torch.corrcoef(offsets)[0, 1])) < 0.25
    # each reset starts its world at its own random clock phase
    assert float(env.phase.min()) < 0.05 and float(env.phase.max()) > 0.95


def test_slow_freq_shift_moves_only_slow_clocks() -> None:
    from cassie_dash.gait.schedule import HandTuned

    cfg = RunTaskConfig(num_envs=512, nthread=1, curriculum=False, slow_freq_shift=1.0)
    env = RunTask(cfg)
    _, f0 = HandTuned()(env.speed_cmd)
    # the box's centre moves by shift x (1 - v / slow_clock_speed), clipped at 0 from 2 m/s
    expect = f0 + 1.0 * (1.0 - env.speed_cmd / 2.0).clamp(0.0, 1.0)
    inside = (env.freq - expect).abs() <= cfg.freq_offset + 1e-6
    clipped = env.freq >= cfg.freq_range[1] - 1e-6
    assert (inside | clipped).all()
    zero = env.speed_cmd == 0
    assert zero.any() and (env.freq[zero] > f0[zero] + 0.3).all()
    fast = env.speed_cmd >= 2.0
    assert ((env.freq[fast] - f0[fast]).abs() <= cfg.freq_offset + 1e-6).all()
    with pytest.raises(ValueError, match="slow_freq_shift=3"):
        RunTaskConfig(slow_freq_shift=3.0)
    # a shift the other way is clipped at the lowest valid frequency (never 0 or backwards)
    down = RunTask(replace(cfg, slow_freq_shift=-2.0))
    assert float(down.freq.min()) == cfg.freq_range[0]


@pytest.mark.parametrize("prob", [0.0, 1.0])
def test_zero_speed_probability_extremes(prob: float) -> None:
    env = RunTask(RunTaskConfig(num_envs=64, nthread=1, curriculum=False, zero_speed_prob=prob))
    assert bool((env.speed_cmd == 0).all()) == (prob == 1.0)
    assert bool((env.speed_cmd == 0).any()) == (prob == 1.0)


def test_stop_commands_take_the_stop_ranges() -> None:
    cfg = RunTaskConfig(num_envs=256, nthread=1, curriculum=False, stop_prob=0.5)
    env = RunTask(cfg)
    stop = env.speed_cmd < 0  # U[-0.2, 0): a forward draw is >= 0
    assert 0.35 < float(stop.float().mean()) < 0.65
    assert (env.speed_cmd[stop] >= cfg.stop_speed[0]).all()
    assert ((env.freq[stop] >= 2.2) & (env.freq[stop] <= 2.8)).all()
    ratio0, _ = env.schedule(env.speed_cmd[stop])
    assert torch.allclose(env.ratio[stop], ratio0)  # the schedule's stepping-in-place ratio
    assert (env.freq[~stop] <= 1.875 + cfg.freq_offset + 1e-6).all()  # forward: the schedule's
    rare = RunTask(replace(cfg, stop_prob=0.2))
    assert 0.1 < float((rare.speed_cmd < 0).float().mean()) < 0.3
    base = RunTask(RunTaskConfig(num_envs=256, nthread=1, curriculum=False))
    assert (base.speed_cmd >= 0).all()  # stop_prob 0 (default): forward commands only
    # a ramped stop command ramps down from the command being run, as a forward one does
    ramped = RunTask(replace(cfg, num_envs=4, stop_prob=1.0, ramp_prob=1.0))
    ramped.speed_cmd[:] = 1.0
    ramped._sample(torch.arange(4))
    assert (ramped.speed_target < 0).all() and (ramped.speed_cmd == 1.0).all()
    with pytest.raises(ValueError, match=r"stop_speed=\(-0.2, 0.5\)"):
        RunTaskConfig(stop_speed=(-0.2, 0.5))
    with pytest.raises(ValueError, match="stop_freq"):
        RunTaskConfig(stop_freq=(2.0, 4.0))


def test_frontier_sampling_fills_the_top_band() -> None:
    def top_share(prob: float) -> float:
        cfg = RunTaskConfig(num_envs=512, nthread=1, zero_speed_prob=0.0, frontier_prob=prob)
        env = RunTask(cfg)  # curriculum on: v_max = 1.5, band [0.75, 1.5]
        assert (env.speed_cmd <= env.speed_max + 1e-6).all()
        return float((env.speed_cmd >= env.speed_max - cfg.curriculum_band).float().mean())

    assert 0.4 < top_share(0.0) < 0.6  # uniform: the band is half of [0, 1.5]
    assert top_share(1.0) == 1.0
    assert 0.6 < top_share(0.5) < 0.85  # 0.5 + 0.5 * 0.5


def test_a_resampled_command_reaches_the_steps_state_whole() -> None:
    """Commands resampled after the reward: the state the observation is built from carries
    the new ratio and the swing indicators of the new ratio (not the old one's)."""
    cfg = RunTaskConfig(num_envs=8, nthread=1, curriculum=False, resample_prob=1.0)
    env = RunTask(cfg)
    env.auto_reset = False
    for _ in range(3):
        env.step(torch.zeros(8, 10))
        st = env._state
        want = clock.swing_indicator(clock.foot_phases(st.phase), st.ratio[:, None], cfg.kappa)
        assert torch.equal(st.ratio, env.ratio) and torch.allclose(st.swing, want)


def test_pinned_commands_must_be_one_finite_value_per_world() -> None:
    env = RunTask(RunTaskConfig(num_envs=4, nthread=1))
    ok = torch.ones(4)
    with pytest.raises(ValueError, match=r"speed has shape \(1,\).*want \(4,\)"):
        env.set_commands(torch.ones(1), ok, ok)
    with pytest.raises(ValueError, match="freq .*finite: False"):
        env.set_commands(ok, ok * 0.5, torch.tensor([1.0, float("nan"), 1.0, 1.0]))
    with pytest.raises(ValueError, match=r"ratio=\[1.0\]: allowed range \(0, 1\)"):
        env.set_commands(ok, torch.tensor([0.5, 0.5, 1.0, 0.5]), ok)  # the clock's domain
    with pytest.raises(ValueError, match=r"freq=\[0.0\]: allowed range \(0, 10\]"):
        env.set_commands(ok, ok * 0.5, torch.tensor([1.0, 0.0, 1.0, 1.0]))
    assert env.fixed_commands is None  # nothing pinned by a refused call


def test_a_curriculum_below_the_speed_range_starts_at_its_bottom() -> None:
    """speed_range (2, 5) under the default curriculum start 1.5: commands stay in the range."""
    env = RunTask(RunTaskConfig(num_envs=64, nthread=1, speed_range=(2.0, 5.0), zero_speed_prob=0))
    assert env.speed_max == 2.0
    assert bool(((env.speed_cmd >= 2.0) & (env.speed_cmd <= 2.0 + 1e-6)).all())
    env.load_task_state({"speed_max": 1.5, "curriculum_score": 0.5})  # an older level
    assert env.speed_max == 2.0


def test_settled_speed_error_skips_the_first_seconds_of_each_command() -> None:
    cfg = RunTaskConfig(num_envs=4, nthread=1, curriculum=False, resample_prob=0.0)
    env = RunTask(cfg)
    env.auto_reset = False  # a fall must not restart the episode buffers mid-test
    env.reset()
    settle = round(cfg.curriculum_settle_s / env.policy_dt)
    zero = torch.zeros(4, 10)
    for _ in range(settle + 5):
        env.step(zero)
    torch.testing.assert_close(env.ep_settled_steps, torch.full((4,), 6.0))
    assert (env.ep_settled_err <= env.ep_speed_err).all()
    env._sample(torch.arange(2))  # a new command restarts the settling clock and its error:
    assert env.cmd_age.tolist()[:2] == [0, 0] and (env.cmd_age[2:] > 0).all()
    assert env.ep_settled_steps.tolist() == [0.0, 0.0, 6.0, 6.0]  # the episode's end judges
    assert env.ep_settled_err[:2].eq(0).all() and env.ep_settled_err[2:].gt(0).all()  # it alone
    # pinned commands (evaluation) restart the clock at every reset too
    env.set_commands(torch.full((4,), 1.0), env.ratio.clone(), env.freq.clone())
    env.step(zero)
    env._reset(torch.tensor([3]))
    assert env.cmd_age.tolist()[3] == 0 and env.ep_settled_steps[3] == 0


def test_ramped_commands_move_linearly_to_their_target() -> None:
    cfg = RunTaskConfig(
        num_envs=6, nthread=1, curriculum=False, resample_prob=0.0, ramp_prob=1.0, ramp_s=(0.5, 1.0)
    )
    env = RunTask(cfg)
    env.auto_reset = False
    env.reset()
    # a ramped reset starts the command at the start speed (the pelvis's initial velocity)
    v0 = env.sim.read().qvel[:, 0:2].float().norm(dim=-1)  # along the start heading
    torch.testing.assert_close(env.speed_cmd, v0, atol=1e-4, rtol=0)
    start, target, steps = env.speed_cmd.clone(), env.speed_target.clone(), env.ramp_steps.clone()
    assert ((steps >= 0.5 / env.policy_dt - 1) & (steps <= 1.0 / env.policy_dt + 1)).all()
    zero = torch.zeros(6, 10)

    def follows_the_ramp(start: torch.Tensor, target: torch.Tensor, steps: torch.Tensor) -> None:
        for k in range(1, int(steps.max()) + 3):
            env.step(zero)
            for i in range(6):  # oracle: a plain linear ramp per world, held at the target
                frac = min(k / float(steps[i]), 1.0)
                want = float(start[i] + (target[i] - start[i]) * frac)
                assert abs(float(env.speed_cmd[i]) - want) < 1e-4
        assert torch.equal(env.speed_cmd, target)

    follows_the_ramp(start, target, steps)
    # a new command ramps from the one being run, down as well as up
    env._sample(torch.arange(6))
    assert torch.equal(env.speed_cmd, target)
    nxt = env.speed_target.clone()
    assert (nxt < target).any() and (nxt > target).any()
    follows_the_ramp(target, nxt, env.ramp_steps.clone())
    # with ramp_prob < 1, the commands not ramped arrive at once
    mixed = RunTask(replace(cfg, num_envs=64, ramp_prob=0.5))
    jump = mixed.ramp_steps == 0
    assert jump.any() and (~jump).any()
    assert torch.equal(mixed.speed_cmd[jump], mixed.speed_target[jump])
    # no ramps: a new command arrives at once
    env2 = RunTask(replace(cfg, ramp_prob=0.0))
    env2._sample(torch.arange(6))
    assert torch.equal(env2.speed_cmd, env2.speed_target)
    with pytest.raises(ValueError, match="ramp_s"):
        RunTaskConfig(ramp_s=(2.0, 1.0))


def test_reward_terms_on_constructed_states() -> None:
    still = constructed_state(foot_vel=(0.0, 0.0), swing=(0.0, 0.0))
    slide = constructed_state(foot_vel=(0.5, 0.0), swing=(0.0, 0.0))
    assert R.stance_speed(slide, 0) > R.stance_speed(still, 0)
    loaded_swing = constructed_state(foot_force=(300.0, 0.0), swing=(1.0, 0.0))
    free_swing = constructed_state(foot_force=(0.0, 0.0), swing=(1.0, 0.0))
    assert R.swing_force(loaded_swing, 0) > R.swing_force(free_swing, 0) == 0
    # the slow clock term is the full swing force at 0 m/s, half at v_gate / 2, none beyond
    # (a stop command's small backward speed pays the full force too: the gate stops at 1)
    for cmd, frac in ((-0.2, 1.0), (0.0, 1.0), (1.0, 0.5), (2.0, 0.0), (4.0, 0.0)):
        st = constructed_state(foot_force=(300.0, 0.0), swing=(1.0, 0.0), cmd=cmd)
        assert float(R.slow_swing_force(st, 0, 2.0)) == pytest.approx(300.0 * frac)
    with pytest.raises(ValueError, match="slow_clock_speed=0"):
        RunTaskConfig(slow_clock_speed=0.0)
    # speed error is monotone in |v - v*|, zero inside the dead zone
    errs = [float(R.forward_speed(constructed_state(vx=v, cmd=3.0))) for v in (3.0, 2.5, 2, 1)]
    assert errs[0] == 0 and errs == sorted(errs)
    # the shortfall is one-sided: v* - v below the command, nothing at or past it
    short = [float(R.speed_shortfall(constructed_state(vx=v, cmd=3.0))) for v in (4, 3, 2, 0)]
    assert short == pytest.approx([0.0, 0.0, 1.0, 3.0])


@pytest.fixture(scope="module")
def run_terms() -> dict:
    return RunTask(RunTaskConfig(num_envs=1, nthread=1)).reward_terms()


@pytest.mark.parametrize("foot", [0, 1])
def test_the_run_tasks_per_foot_terms_read_their_own_foot(run_terms: dict, foot: int) -> None:
    """Each `_left` / `_right` term costs its own foot alone: a loaded swinging foot, a sliding
    stance foot (not a moving swing foot), a swinging foot below its apex height."""
    side, other = ("left", "right") if foot == 0 else ("right", "left")
    one = tuple(float(i == foot) for i in range(2))

    def cost(name: str, st) -> float:
        return float(run_terms[name](st))

    st = constructed_state(foot_force=tuple(300.0 * x for x in one), swing=one, cmd=0.5)
    assert (
        cost(f"swing_force_{side}", st) == pytest.approx(300.0)
        and cost(f"swing_force_{other}", st) == 0
    )
    assert cost(f"slow_swing_force_{side}", st) > 0 and cost(f"slow_swing_force_{other}", st) == 0
    slide = constructed_state(foot_vel=tuple(0.5 * x for x in one))
    assert cost(f"stance_speed_{side}", slide) == pytest.approx(0.5)
    assert cost(f"stance_speed_{other}", slide) == 0
    swinging = constructed_state(foot_vel=tuple(0.5 * x for x in one), swing=one)
    assert cost(f"stance_speed_{side}", swinging) == 0  # a swing foot is meant to move
    low = constructed_state(swing=one, cmd=3.0)  # both feet on the ground, one of them swinging
    assert cost(f"swing_height_{side}", low) > 0 and cost(f"swing_height_{other}", low) == 0
    low.foot_pos[0, foot, 2] = 1.0  # above any apex target
    assert cost(f"swing_height_{side}", low) == 0


def test_forward_speed_has_a_dead_zone_of_5_cm_per_s(run_terms: dict) -> None:
    err = [
        float(run_terms["forward_speed"](constructed_state(vx=v, cmd=3.0)))
        for v in (2.96, 3.04, 3.1, 2.8)
    ]
    assert err == pytest.approx([0.0, 0.0, 0.05, 0.15], abs=1e-6)  # float32


def test_manager_bounds_and_nan_guard() -> None:
    terms = {"a": lambda s: torch.tensor([0.0, 1.0, float("nan")]), "b": lambda s: torch.zeros(3)}
    m = RewardManager(terms, {"a": TermWeight(1.0, 1.0), "b": TermWeight(3.0, 1.0)})
    r, log = m.compute(None)  # type: ignore[arg-type]
    assert torch.isfinite(r).all() and ((r >= 0) & (r <= 1)).all()
    assert float(r[0]) == pytest.approx(1.0) and float(r[2]) == pytest.approx(0.75)
    assert m.nonfinite_count == 1 and "/reward/a" in log
    for bad in (TermWeight(float("nan"), 1.0), TermWeight(1.0, math.inf), TermWeight(-1.0, 1.0)):
        with pytest.raises(ValueError, match="reward term 'a': weight and scale must be finite"):
            RewardManager(terms, {"a": bad, "b": TermWeight(3.0, 1.0)})


def test_manager_kernels_scales_and_per_term_logs_match_a_plain_formula() -> None:
    """Oracle: reward = sum_i (w_i / sum w) exp(-s_i q_i) with each term's own scale; the log
    holds each term's mean weighted kernel (they sum to the mean reward) and its mean raw cost
    (a NaN cost logged as 0); a zero-weight term is not evaluated, logged nor counted."""
    qa, qb = [0.0, 2.0, float("nan")], [1.0, 0.5, 3.0]
    terms = {
        "a": lambda s: torch.tensor(qa),
        "b": lambda s: torch.tensor(qb),
        "off": lambda s: torch.full((3,), float("nan")),  # weight 0: never reaches the reward
    }
    weights = {"a": TermWeight(1.0, 0.5), "b": TermWeight(3.0, 2.0), "off": TermWeight(0.0, 1.0)}
    m = RewardManager(terms, weights)
    r, log = m.compute(None)  # type: ignore[arg-type]
    ka = [math.exp(-0.5 * q) if math.isfinite(q) else 0.0 for q in qa]
    kb = [math.exp(-2.0 * q) for q in qb]
    want = [0.25 * a + 0.75 * b for a, b in zip(ka, kb, strict=True)]
    assert r.tolist() == pytest.approx(want, abs=1e-6)
    assert m.names == ["a", "b"] and m.nonfinite_count == 1
    assert sorted(log) == ["/cost/a", "/cost/b", "/reward/a", "/reward/b"]
    assert float(log["/reward/a"]) == pytest.approx(0.25 * sum(ka) / 3, abs=1e-6)
    assert float(log["/reward/b"]) == pytest.approx(0.75 * sum(kb) / 3, abs=1e-6)
    assert float(log["/reward/a"] + log["/reward/b"]) == pytest.approx(float(r.mean()), abs=1e-6)
    assert float(log["/cost/a"]) == pytest.approx(2.0 / 3, abs=1e-6)  # the NaN counted as 0
    assert float(log["/cost/b"]) == pytest.approx(1.5, abs=1e-6)
    with pytest.raises(ValueError, match="at least one term needs a positive weight"):
        RewardManager(terms, {"a": TermWeight(0.0, 1.0), "b": TermWeight(0.0, 1.0)})


def test_random_actions_with_randomization_no_nan() -> None:
    cfg = RunTaskConfig(num_envs=8, nthread=2, randomization=RandomizationConfig(enabled=True))
    env = RunTask(cfg)
    g = torch.Generator().manual_seed(0)
    for _ in range(2000):
        obs, rew, _, _ = env.step(torch.randn((8, 10), generator=g))
        assert torch.isfinite(rew).all()
        assert torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all()
    assert env.manager.nonfinite_count == 0


def test_same_seed_same_trajectory() -> None:
    def run() -> torch.Tensor:
        env = RunTask(RunTaskConfig(num_envs=4, nthread=2, seed=7))
        g = torch.Generator().manual_seed(1)
        for _ in range(30):
            obs, *_ = env.step(0.3 * torch.randn((4, 10), generator=g))
        return obs["critic"]

    assert torch.equal(run(), run())


def test_fall_penalty_is_subtracted_on_falls_only() -> None:
    # min_height 1.0 m sits above the start height: worlds fall on their first steps.
    def first_steps(penalty: float) -> tuple[torch.Tensor, torch.Tensor]:
        env = RunTask(
            RunTaskConfig(num_envs=6, nthread=1, seed=3, min_height=1.0, fall_penalty=penalty)
        )
        rews, falls = [], []
        for _ in range(3):
            _, rew, _, extras = env.step(torch.zeros(6, 10))
            rews.append(rew)
            falls.append(extras["terminated"])
        return torch.stack(rews), torch.stack(falls)

    base, fell = first_steps(0.0)
    pen, fell_p = first_steps(5.0)
    assert fell.any() and torch.equal(fell, fell_p)
    assert torch.allclose(pen, base - 5.0 * fell.float())
    with pytest.raises(ValueError, match="fall_penalty"):
        RunTaskConfig(fall_penalty=-1.0)


def test_nan_actions_act_as_zero() -> None:
    """A NaN from the policy never reaches the simulator: it is the neutral target."""

    def obs_after(actions: torch.Tensor) -> torch.Tensor:
        env = RunTask(RunTaskConfig(num_envs=3, nthread=1, seed=5))
        for _ in range(3):
            obs, rew, *_ = env.step(actions)
            assert torch.isfinite(rew).all()
        return obs["critic"]

    bad = torch.zeros(3, 10)
    bad[1, [0, 4]] = float("nan")
    bad[2] = float("nan")
    assert torch.equal(obs_after(bad), obs_after(torch.zeros(3, 10)))


def test_a_diverged_world_earns_nothing_and_ends_alone() -> None:
    """A world whose physics blew up gets reward 0 and a termination; the others step on."""
    env = RunTask(RunTaskConfig(num_envs=3, nthread=1, seed=2))
    ref = RunTask(RunTaskConfig(num_envs=3, nthread=1, seed=2))
    env.sim._qvel[1, 0] = float("nan")
    obs, rew, dones, extras = env.step(torch.zeros(3, 10))
    obs_r, rew_r, *_ = ref.step(torch.zeros(3, 10))
    assert float(rew[1]) == 0.0 and float(rew_r[1]) > 0.0
    assert extras["terminated"].tolist() == [False, True, False] and bool(dones[1])
    assert float(extras["log"]["/metrics/diverged"]) == 1.0
    assert torch.equal(rew[[0, 2]], rew_r[[0, 2]])
    assert torch.equal(obs["critic"][[0, 2]], obs_r["critic"][[0, 2]])
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all()


def test_a_fall_on_the_last_step_is_not_a_time_out() -> None:
    """rsl-rl bootstraps time-outs from the critic: a world that falls on its episode's last
    step must be a termination only."""

    def run(steps: int, episode_steps: int, min_height: float) -> tuple[torch.Tensor, ...]:
        cfg = RunTaskConfig(
            num_envs=4, nthread=1, seed=3, min_height=min_height, episode_steps=episode_steps,
            curriculum_settle_s=0.0,
        )  # fmt: skip
        env = RunTask(cfg)
        falls, outs = [], []
        for _ in range(steps):
            _, _, _, extras = env.step(torch.zeros(4, 10))
            falls.append(extras["terminated"])
            outs.append(extras["time_outs"])
        return torch.stack(falls), torch.stack(outs)

    # min_height 1.0 m sits above the start height: every world falls within a few steps
    fell, _ = run(3, 1000, 1.0)
    k = int(fell.any(1).nonzero()[0])  # the first step with a fall
    fell_k, out_k = run(k + 1, k + 1, 1.0)  # the same steps, the episode ending at step k
    assert torch.equal(fell_k, fell[: k + 1]) and fell_k[k].any()
    assert torch.equal(out_k[k], ~fell_k[k]) and not out_k[:k].any()
    fell_up, out_up = run(k + 1, k + 1, 0.3)  # standing worlds time out there instead
    assert not fell_up.any() and out_up[k].all() and not out_up[:k].any()


def test_mirror_maps_are_involutions() -> None:
    env = RunTask(RunTaskConfig(num_envs=3, nthread=1))
    o = env.get_observations()
    for group in ("policy", "critic"):
        x = o[group]
        assert torch.allclose(env.mirror_obs(group, env.mirror_obs(group, x)), x)
    a = torch.randn(3, 10)
    assert torch.equal(env.mirror_actions(env.mirror_actions(a)), a)
    q, v = torch.randn(3, 35), torch.randn(3, 32)
    assert torch.equal(mirror_qpos(mirror_qpos(q)), q) and torch.equal(
        mirror_qvel(mirror_qvel(v)), v
    )


def test_mirrored_state_under_mirrored_actions_stays_mirrored() -> None:
    """World 1 starts as the mirror of world 0 and gets mirrored actions for 20 steps."""
    cfg = RunTaskConfig(
        num_envs=2,
        nthread=1,
        randomization=RandomizationConfig(enabled=False),
        noise=NoiseConfig(enabled=False),
        curriculum=False,
    )
    env = RunTask(cfg)
    q0 = env.nominal_qpos.clone()
    q0[7] += 0.03  # an asymmetric start (left hip roll)
    q0[9] += 0.05
    qpos = torch.stack([q0, mirror_qpos(q0)])
    qvel = torch.zeros(2, 32)
    env.sim.reset(torch.arange(2), qpos, qvel, env.neutral.expand(2, 10))
    env.set_commands(torch.ones(2), torch.full((2,), 0.5), torch.full((2,), 1.5))
    env.phase[:] = torch.tensor([0.1, 0.6])
    g = torch.Generator().manual_seed(0)
    for _ in range(20):
        a0 = 0.1 * torch.randn((1, 10), generator=g)
        env.step(torch.cat([a0, env.mirror_actions(a0)]))
    o = env.get_observations()
    assert torch.allclose(env.mirror_obs("policy", o["policy"][:1]), o["policy"][1:], atol=0.05)
    # the critic's too (privileged feet swapped): a map that only undoes itself would not do
    c = o["critic"]
    assert torch.allclose(env.mirror_obs("critic", c[:1]), c[1:], atol=0.05)
    assert not torch.allclose(c[:1], c[1:], atol=0.05)


def test_gymnasium_env_passes_check_env() -> None:
    import warnings

    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import cassie_dash.tasks.gym  # noqa: F401  (registers CassieRun-v0)

    env = gym.make("CassieRun-v0")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unbounded Box warnings: observations are unbounded
        check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (40,)


def test_curriculum_promotes_on_good_top_speed_episodes_only() -> None:
    env = RunTask(RunTaskConfig(num_envs=8, nthread=1, curriculum=True, curriculum_start=1.5))
    ids = torch.arange(8)
    env.speed_cmd[:] = 1.4
    env.episode_length_buf[:] = env.max_episode_length
    ran = torch.ones(8, dtype=torch.bool)  # every episode ran to its time limit
    settled = env.max_episode_length - 80  # steps after the 2 s settle
    env.ep_settled_steps[:] = settled
    env.ep_settled_err[:] = 5.0 * settled  # bad tracking: no promotion
    for _ in range(20):
        env._log_episode_end(ids, ran, {})
    assert env.speed_max == 1.5
    env.ep_settled_steps[:] = 0  # no settled step at all: no evidence either way
    env.ep_settled_err[:] = 0.0
    for _ in range(20):
        env._log_episode_end(ids, ran, {})
    assert env.speed_max == 1.5
    # a slow start (large whole-episode error) does not block a promotion: the settled error
    # is what counts
    env.ep_speed_err[:] = 5.0 * env.max_episode_length
    env.ep_settled_steps[:] = settled
    env.ep_settled_err[:] = 0.1 * settled  # good tracking near the top
    calls = 0
    while env.speed_max == 1.5 and calls < 50:
        env._log_episode_end(ids, ran, {})
        calls += 1
    assert env.speed_max == 1.75 and calls >= 4  # one promotion, after sustained evidence
    assert env.curriculum_score == 0.0  # the new level starts its evidence afresh
    env._log_episode_end(ids, ran, {})
    assert env.speed_max == 1.75
    state = env.task_state()
    env2 = RunTask(RunTaskConfig(num_envs=1, nthread=1))
    env2.load_task_state(state)
    assert env2.speed_max == 1.75
    env2.load_task_state({"speed_max": 1.75, "curriculum_score": 0.5})  # the score comes back
    assert env2.curriculum_score == 0.5
    flat = RunTask(RunTaskConfig(num_envs=1, nthread=1, curriculum=False))
    flat.load_task_state(state)  # no curriculum: the saved level does not narrow the range
    assert flat.speed_max == 5.0
    # a higher configured start raises a resumed level (never lowers it)
    env3 = RunTask(RunTaskConfig(num_envs=1, nthread=1, curriculum_start=4.0))
    env3.load_task_state(state)
    assert env3.speed_max == 4.0 and env3.curriculum_score == 0.0
    # a resume with a narrower speed range caps the saved level at the new top
    env4 = RunTask(RunTaskConfig(num_envs=1, nthread=1, speed_range=(0.0, 1.6)))
    env4.load_task_state(state)
    assert env4.speed_max == 1.6


def test_the_curriculum_score_is_a_running_mean_over_judged_episodes() -> None:
    """Oracle: each judged top-band episode moves the score by s <- 0.95 s + 0.05 good, so a run
    of good episodes gives 1 - 0.95^n, and the level rises when it first exceeds 0.8: on the
    32nd (0.95^31 = 0.204, 0.95^32 = 0.194). The new level is capped at the range's top."""
    env = RunTask(RunTaskConfig(num_envs=1, nthread=1, speed_range=(0.0, 1.6)))
    one, ran = torch.arange(1), torch.ones(1, dtype=torch.bool)
    env.speed_cmd[:] = env.speed_max
    env.ep_settled_steps[:], env.ep_settled_err[:] = 100.0, 0.0  # good: tracked, ran the whole
    for n in range(1, 32):
        env._log_episode_end(one, ran, {})
        assert env.curriculum_score == pytest.approx(1 - 0.95**n, abs=1e-6) and env.speed_max == 1.5
    env._log_episode_end(one, ran, {})
    assert env.speed_max == 1.6 and env.curriculum_score == 0.0  # 1.5 + 0.25, capped at 1.6
    env.speed_cmd[:] = env.speed_max
    for _ in range(40):
        env._log_episode_end(one, ran, {})
    assert env.speed_max == 1.6


def test_top_band_episodes_that_fell_or_ran_pinned_commands_never_promote() -> None:
    """A fall is not a good episode whatever its settled error (it is judged, as a failure),
    and episodes on pinned commands (evaluation, search) leave the curriculum alone."""
    env = RunTask(RunTaskConfig(num_envs=8, nthread=1))
    ids = torch.arange(8)
    env.speed_cmd[:] = env.speed_max
    env.ep_settled_steps[:], env.ep_settled_err[:] = 100.0, 0.0  # perfect tracking
    fell = torch.zeros(8, dtype=torch.bool)
    for _ in range(50):
        env._log_episode_end(ids, fell, {})
    assert env.speed_max == 1.5 and env.curriculum_score == 0.0
    env.set_commands(torch.full((8,), 1.5), torch.full((8,), 0.5), torch.full((8,), 1.5))
    env.ep_settled_steps[:], env.ep_settled_err[:] = 100.0, 0.0
    for _ in range(50):
        env._log_episode_end(ids, ~fell, {})
    assert env.speed_max == 1.5 and env.curriculum_score == 0.0


def test_a_ramped_command_settles_from_its_arrival() -> None:
    """The settle time that promotion waits for counts from the end of a command's ramp (a
    plain count per world: steps k with k - ramp_steps >= settle_s / dt)."""
    cfg = RunTaskConfig(
        num_envs=6,
        nthread=1,
        curriculum=False,
        resample_prob=0.0,
        ramp_prob=1.0,
        ramp_s=(0.25, 0.75),
        curriculum_settle_s=0.25,
    )
    env = RunTask(cfg)
    env.auto_reset = False
    env.reset()
    settle, ramps = round(cfg.curriculum_settle_s / env.policy_dt), env.ramp_steps.tolist()
    assert min(ramps) > 0 and len(set(ramps)) > 1
    steps = int(max(ramps)) + settle + 3
    for _ in range(steps):
        env.step(torch.zeros(6, 10))
    want = [float(max(steps - int(r) - settle + 1, 0)) for r in ramps]
    assert env.ep_settled_steps.tolist() == want


def test_each_randomization_draw_spans_its_own_range() -> None:
    """Every knob is drawn uniformly over its configured range (both ends reached, nothing
    outside): the CoM offset on both sides of zero, each range its own field's."""
    from cassie_dash.sim.randomize import sample_params

    cfg = RandomizationConfig(
        enabled=True, friction=(0.3, 0.4), mass=(0.5, 0.6), com=0.02, damping=(2.0, 2.5),
        spring=(0.7, 0.75), kp=(1.2, 1.3), kd=(0.6, 0.7), efficiency=(0.8, 0.85),
        contact_stiffness=(1.4, 1.5), delay=(0.001, 0.002),
    )  # fmt: skip
    p = sample_params(cfg, 4000, 26, 32, torch.Generator().manual_seed(0))
    ranges = {
        "friction_scale": cfg.friction, "mass_scale": cfg.mass, "com_offset": (-0.02, 0.02),
        "damping_scale": cfg.damping, "spring_scale": cfg.spring, "kp_scale": cfg.kp,
        "kd_scale": cfg.kd, "torque_efficiency": cfg.efficiency,
        "contact_stiffness_scale": cfg.contact_stiffness, "delay_s": cfg.delay,
    }  # fmt: skip
    assert set(ranges) <= set(p)
    for name, (lo, hi) in ranges.items():
        x, tol = p[name], 0.02 * (hi - lo)
        assert float(x.min()) >= lo and float(x.max()) <= hi, name
        assert float(x.min()) < lo + tol and float(x.max()) > hi - tol, name


def test_resets_draw_symmetric_start_noise_encoder_offsets_and_fresh_pushes() -> None:
    """Hip and heading noise of the start and the encoder offsets are symmetric about zero
    and within their bounds; the actor's motor positions carry the offsets (the critic's do
    not); a reset restarts the world's push countdown; the critic's mass input is the
    pelvis's."""
    from cassie_dash.tasks.env import HIP_QPOS_IDX
    from cassie_dash.tasks.push import PushConfig

    n = 64
    cfg = RunTaskConfig(
        num_envs=n, nthread=1, seed=4, randomization=RandomizationConfig(enabled=True),
        noise=NoiseConfig(enabled=False), push=PushConfig(speed=0.5, interval_s=(3.0, 3.0)),
    )  # fmt: skip
    env = RunTask(cfg)
    qpos, _, yaw = env._perturbed_nominal(4000)
    hips = list(HIP_QPOS_IDX)
    dev = qpos[:, hips] - env.nominal_qpos[hips]
    assert float(dev.abs().max()) <= 0.05 and float(dev.min()) < -0.045 and float(dev.max()) > 0.045
    assert float(yaw.min()) < -0.09 and float(yaw.max()) > 0.09
    off = env.encoder_offset
    bound = cfg.randomization.encoder_offset
    assert float(off.abs().max()) <= bound and float(off.min()) < -0.8 * bound
    assert float(off.max()) > 0.8 * bound
    o = env.get_observations()
    actor_motor, clean_motor = o["policy"][:, 7:17], o["critic"][:, 7:17]
    assert torch.allclose(actor_motor - clean_motor, off, atol=1e-6)
    pelvis = env.sim.model.body("cassie-pelvis").id
    assert torch.equal(env._param_obs()[:, 1], env.params["mass_scale"][:, pelvis])
    env.pusher.countdown[:] = 1.0  # every world about to be kicked
    env._reset(torch.tensor([3]))
    assert float(env.pusher.countdown[3]) == pytest.approx(3.0 / env.policy_dt)
    assert float(env.pusher.countdown[0]) == 1.0


def test_stand_starts_come_from_the_library_at_its_rate_with_its_velocities() -> None:
    """A library start is that pose (moved to the origin) with its own velocities, drawn with
    probability library_prob; the others are perturbed nominal stands at rest."""
    from cassie_dash.tasks.stand import StandTask, StandTaskConfig

    k = 5
    q = torch.tensor(NOMINAL_QPOS, dtype=torch.float32).repeat(k, 1)
    q[:, 0] = torch.arange(k, dtype=torch.float32) + 10.0  # far down the track
    q[:, 9] += 0.01 * torch.arange(k)  # each pose its own hip pitch
    v = torch.zeros(k, 32)
    v[:, 0] = torch.arange(k, dtype=torch.float32) + 1.0  # and its own speed
    lib = {"qpos": q, "qvel": v}
    cfg = StandTaskConfig(num_envs=2, nthread=1, seed=1, library_prob=0.7, mirror_library=False)
    env = StandTask(cfg, library=lib)
    qpos, qvel = env._start_state(torch.arange(4000))
    from_lib = qvel[:, 0] > 0.5
    assert 0.67 < float(from_lib.float().mean()) < 0.73
    j = (qvel[from_lib, 0] - 1.0).round().long()  # which pose each library start took
    assert torch.allclose(qpos[from_lib, 2:], q[j, 2:]) and not qpos[from_lib, :2].any()
    assert not qvel[~from_lib].any()
    assert len(set(j.tolist())) == k


def test_stand_reward_terms_use_the_configs_targets() -> None:
    from cassie_dash.tasks.stand import StandTask, StandTaskConfig

    from .helpers import constructed_state

    cfg = StandTaskConfig(num_envs=1, nthread=1)
    terms = StandTask(cfg).reward_terms()
    st = constructed_state()
    st.foot_pos[0, 0, 1], st.foot_pos[0, 1, 1] = cfg.stance_width / 2, -cfg.stance_width / 2
    st.base_pos[0, 2] = cfg.height
    assert float(terms["stance_width"](st)) == pytest.approx(0.0, abs=1e-6)
    assert float(terms["height"](st)) == pytest.approx(0.0, abs=1e-6)
    st.base_pos[0, 2] = cfg.height - 0.1
    assert float(terms["height"](st)) == pytest.approx(0.1, abs=1e-6)


def test_sensor_noise_has_each_blocks_own_sigma() -> None:
    """The actor's robot state less the critic's clean one: Gaussian per block with the
    configured sigmas (the passive joints take the motors')."""
    noise = NoiseConfig(orientation=0.01, gyro=0.02, motor_pos=0.04, motor_vel=0.08)
    cfg = RunTaskConfig(num_envs=500, nthread=2, seed=0, noise=noise,
                        randomization=RandomizationConfig(enabled=False))  # fmt: skip
    o = RunTask(cfg).get_observations()
    d = o["policy"][:, :35] - o["critic"][:, :35]
    blocks = {(0, 4): 0.01, (4, 7): 0.02, (7, 17): 0.04, (17, 27): 0.08, (27, 31): 0.04}
    blocks[(31, 35)] = 0.08
    for (a, b), sigma in blocks.items():
        assert float(d[:, a:b].std()) == pytest.approx(sigma, rel=0.1), (a, b)


def test_clock_agreement_counts_feet_loaded_as_the_clock_says() -> None:
    """Per world, the fraction of feet loaded in clock stance or unloaded in clock swing; the
    run task logs its mean over the worlds each step (a plain loop over the step's state)."""
    from cassie_dash.tasks.state import CONTACT_N, clock_agreement

    swing = torch.tensor([[0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [0.4, 0.6]])
    force = torch.zeros(4, 2, 3)
    force[0, 0, 2] = CONTACT_N + 1  # stance foot loaded, swing foot free: both agree
    force[1, 1, 2] = CONTACT_N + 1  # stance foot free, swing foot loaded: neither
    force[2, :, 2] = CONTACT_N + 1  # both loaded: the stance foot agrees
    force[3, :, 2] = CONTACT_N  # at the threshold: unloaded; the swing foot (0.6) agrees
    assert clock_agreement(swing, force).tolist() == [1.0, 0.0, 0.5, 0.5]
    env = RunTask(RunTaskConfig(num_envs=3, nthread=1, seed=2))
    for _ in range(5):
        _, _, dones, extras = env.step(
            0.3 * torch.randn(3, 10, generator=torch.Generator().manual_seed(0))
        )
    assert not bool(dones.any())  # no reset replaced the state the step logged
    st, hits = env._state, 0
    for w in range(3):
        for f in range(2):
            hits += (float(st.swing[w, f]) < 0.5) == (float(st.foot_force[w, f, 2]) > CONTACT_N)
    assert float(extras["log"]["/metrics/clock_agreement"]) == pytest.approx(hits / 6)


def test_curriculum_logs_why_promotion_waits() -> None:
    """Of the top-band episodes that end: the fraction that fell (ended short), and the mean
    settled error of those that ran the whole episode; commands below the band do not count."""
    env = RunTask(RunTaskConfig(num_envs=6, nthread=1, curriculum=True, curriculum_start=2.0))
    ids = torch.arange(6)
    env.speed_cmd[:] = torch.tensor([1.9, 1.9, 1.9, 1.9, 0.5, 0.5])  # band: [1.25, 2.0]
    full = env.max_episode_length
    env.episode_length_buf[:] = torch.tensor([full, full, full - 10, 5, full, 5])
    env.ep_settled_steps[:] = torch.tensor([100.0] * 5 + [0.0])  # the last: none settled
    env.ep_settled_err[:] = torch.tensor([10.0, 30.0, 50.0, 70.0, 90.0, 0.0])
    timed_out = env.episode_length_buf >= full
    timed_out[0] = False  # fell on the very last step: a fall, though it lasted full length
    log: dict = {}
    env._log_episode_end(ids, timed_out, log)
    # one value per judged episode (the trainer weighs each episode once)
    assert log["/metrics/curriculum_top_fell"].tolist() == [1.0, 0.0, 1.0, 1.0]
    assert log["/metrics/curriculum_top_error"].tolist() == pytest.approx([0.3])
    # an episode without a settled step has no settled error (no 0 / 0 in the trainer's mean)
    assert log["/metrics/episode_settled_speed_error"].tolist() == pytest.approx(
        [0.1, 0.3, 0.5, 0.7, 0.9]
    )
    log = {}
    env._log_episode_end(torch.tensor([3, 4]), timed_out[[3, 4]], log)  # a fall, a slow one
    assert log["/metrics/curriculum_top_fell"].tolist() == [1.0]
    assert "/metrics/curriculum_top_error" not in log  # none ran the whole episode


def test_an_episode_is_judged_on_its_own_command_when_resampled_on_its_last_step() -> None:
    """The finished episodes' metrics come before the commands change: a new command drawn on
    an episode's last step (which zeroes its settled counters) does not drop it from judging."""
    cfg = RunTaskConfig(num_envs=4, nthread=1, curriculum=True, curriculum_start=2.0)
    env = RunTask(replace(cfg, resample_prob=1.0))  # every world draws a new command each step
    env.speed_cmd[:] = env.speed_target[:] = 1.9  # in the top band (1.25, 2.0]
    env.episode_length_buf[:] = env.max_episode_length - 1  # this step ends every episode
    env.ep_settled_steps[:] = 100.0
    env.ep_settled_err[:] = 10.0
    _, _, dones, extras = env.step(torch.zeros(4, 10))
    assert bool(dones.all())
    assert extras["log"]["/metrics/curriculum_top_fell"].numel() == 4


def test_a_zero_width_band_judges_the_frontier_commands_at_the_top_speed() -> None:
    """The top band is closed, [v_max - band, v_max]: with band 0 the frontier draws sit at
    v_max itself, and good episodes there promote (an open band never judged one)."""
    cfg = RunTaskConfig(num_envs=8, nthread=1, curriculum_band=0.0, frontier_prob=1.0,
                        zero_speed_prob=0.0)  # fmt: skip
    env = RunTask(cfg)
    assert bool((env.speed_cmd == env.speed_max).all())  # every command at the frontier
    ids, ran = torch.arange(8), torch.ones(8, dtype=torch.bool)
    env.episode_length_buf[:] = env.max_episode_length
    env.ep_settled_steps[:], env.ep_settled_err[:] = 100.0, 0.0  # perfect tracking
    for _ in range(50):
        env._log_episode_end(ids, ran, {})
    assert env.speed_max == 1.75


def test_an_episode_started_late_logs_its_speed_error_over_the_steps_it_ran() -> None:
    # a randomized episode start (the trainer's --random-episode-starts) shortens the first
    # episode; its mean speed error is over the 3 steps run, not the randomized length
    env = RunTask(RunTaskConfig(num_envs=2, nthread=1, init_speed_prob=0.0, curriculum=False))
    env.reset()
    env.set_commands(torch.full((2,), 3.0), torch.full((2,), 0.5), torch.full((2,), 1.5))
    env.episode_length_buf[:] = env.max_episode_length - 3
    for _ in range(3):
        _, _, dones, extras = env.step(torch.zeros(2, 10))
    assert bool(dones.all()) and bool(extras["time_outs"].all())
    err = extras["log"]["/metrics/episode_speed_error"]
    # standing still at a 3 m/s command: every step misses by about 3 m/s
    assert err.shape == (2,) and bool(((err > 2.5) & (err < 3.5)).all()), err
    # the next episode's mean is over its own steps (the reset restarts the counters)
    env.episode_length_buf[:] = env.max_episode_length - 3
    for _ in range(3):
        _, _, dones, extras = env.step(torch.zeros(2, 10))
    assert bool(dones.all())
    err = extras["log"]["/metrics/episode_speed_error"]
    assert bool(((err > 2.5) & (err < 3.5)).all()), err
