"""Running: gait-conditioned clock reward, forward speed command 0-5 m/s (the paper's task).

Actor observation = robot state (35) + [sin, cos of the phase, ratio, freq, speed command] (5).
Commands: speed ~ U[0, v_max], or with `frontier_prob` from the curriculum's top band, or
exactly 0 with `zero_speed_prob` (v_max grows with a curriculum judged on the speed error after
a 2 s settle), resampled at random times and, with `ramp_prob`, reached by a linear ramp
(advanced in step 6 of `CassieEnv.step`, with the resampling); ratio and freq ~ U within
(+-ratio_offset, +-freq_offset) of the hand-tuned schedule at that speed, clipped to valid
values. With `stop_prob` a command is instead a stop command: a small backward speed on the
dash's quick stepping clock, the conditions of the dash's hand-over to the standing policy.
Reward terms and weights: PRIOR_ART §3, with the speed term strengthened (see
docs/TRAINING.md; the fields: `run_config`). See `CassieEnv` for the order of operations.
"""

from __future__ import annotations

import mujoco
import torch

from cassie_dash.gait import clock
from cassie_dash.gait.schedule import GaitSchedule, HandTuned, swing_height
from cassie_dash.model.constants import FOOT_BODIES, NOMINAL_QPOS
from cassie_dash.tasks.env import CassieEnv
from cassie_dash.tasks.manager import TermWeight
from cassie_dash.tasks.run_config import RunTaskConfig
from cassie_dash.tasks.state import clock_agreement
from cassie_dash.tasks.terms import rewards as R


def nominal_foot_quat(model: mujoco.MjModel) -> torch.Tensor:
    """(2, 4) world orientations of the feet at the nominal stand (heading 0)."""
    data = mujoco.MjData(model)
    data.qpos[:] = NOMINAL_QPOS
    mujoco.mj_kinematics(model, data)
    ids = [model.body(b).id for b in FOOT_BODIES]
    return torch.tensor(data.xquat[ids], dtype=torch.float32)


def _curriculum_floor(cfg: RunTaskConfig) -> float:
    """The curriculum's first top speed: `curriculum_start`, within `speed_range` (a start
    below the range starts at its bottom)."""
    lo, hi = cfg.speed_range
    return min(max(cfg.curriculum_start, lo), hi)


class RunTask(CassieEnv):
    """Gait-conditioned running."""

    task_obs_dim = 5
    task_obs_names = (("clock", 2), ("ratio", 1), ("freq", 1), ("speed_cmd", 1))

    def __init__(self, cfg: RunTaskConfig, sim=None, schedule: GaitSchedule | None = None):
        self.schedule = schedule or HandTuned()
        self.speed_max = _curriculum_floor(cfg) if cfg.curriculum else cfg.speed_range[1]
        self.fixed_commands: tuple[torch.Tensor, ...] | None = None
        super().__init__(cfg, sim)

    # --- terms -------------------------------------------------------------------------------
    def reward_terms(self) -> dict:
        return {
            "forward_speed": R.forward_speed,
            "lateral_speed": R.lateral_speed,
            "orientation": R.pelvis_orientation,
            "swing_force_left": lambda s: R.swing_force(s, 0),
            "swing_force_right": lambda s: R.swing_force(s, 1),
            "stance_speed_left": lambda s: R.stance_speed(s, 0),
            "stance_speed_right": lambda s: R.stance_speed(s, 1),
            "pelvis_acceleration": R.pelvis_acceleration,
            "action_change": R.action_change,
            "torque": R.torque,
            "foot_orientation": lambda s: R.foot_orientation(s, self.foot_ref),
            "swing_height_left": lambda s: R.swing_height(s, 0, swing_height(s.speed_cmd)),
            "swing_height_right": lambda s: R.swing_height(s, 1, swing_height(s.speed_cmd)),
            "slow_swing_force_left": lambda s: R.slow_swing_force(s, 0, self.cfg.slow_clock_speed),
            "slow_swing_force_right": lambda s: R.slow_swing_force(s, 1, self.cfg.slow_clock_speed),
            "speed_shortfall": R.speed_shortfall,
        }

    def reward_weights(self) -> dict[str, TermWeight]:
        return self.cfg.weights

    # --- buffers and commands ----------------------------------------------------------------
    def _init_task_buffers(self) -> None:
        n, dev = self.num_envs, self.device
        self.phase = torch.zeros(n, device=dev)
        self.ratio = torch.zeros(n, device=dev)
        self.freq = torch.zeros(n, device=dev)
        self.speed_cmd = torch.zeros(n, device=dev)  # the command the policy sees
        self.speed_target = torch.zeros(n, device=dev)  # where a ramped command is heading
        self.ramp_steps = torch.zeros(n, device=dev)  # ramp length of the current command
        self.speed_rate = torch.zeros(n, device=dev)  # |change| per policy step (inf: a jump)
        self.swing = torch.zeros(n, 2, device=dev)
        self.ep_speed_err = torch.zeros(n, device=dev)
        self.ep_speed = torch.zeros(n, device=dev)
        self.ep_steps = torch.zeros(n, device=dev)  # steps run (a random episode start is not)
        self.cmd_age = torch.zeros(n, dtype=torch.long, device=dev)  # steps since the command
        # the current command's error summed over its settled steps: what promotion judges
        self.ep_settled_err = torch.zeros(n, device=dev)
        self.ep_settled_steps = torch.zeros(n, device=dev)
        self.foot_ref = nominal_foot_quat(self.sim.model).to(dev)
        self.curriculum_score = 0.0

    def set_commands(self, speed: torch.Tensor, ratio: torch.Tensor, freq: torch.Tensor) -> None:
        """Pin every world's commands (evaluation, search, dash); disables resampling."""
        for name, v in (("speed", speed), ("ratio", ratio), ("freq", freq)):
            if tuple(v.shape) != (self.num_envs,) or not bool(torch.isfinite(v).all()):
                raise ValueError(
                    f"set_commands: {name} has shape {tuple(v.shape)} (finite: "
                    f"{bool(torch.isfinite(v).all())}); want ({self.num_envs},), finite"
                )
        bad_ratio, bad_freq = ratio[(ratio <= 0) | (ratio >= 1)], freq[(freq <= 0) | (freq > 10)]
        for name, bad, want in (("ratio", bad_ratio, "(0, 1)"), ("freq", bad_freq, "(0, 10] Hz")):
            if bad.numel():  # outside the clock's domain
                raise ValueError(f"set_commands: {name}={bad.tolist()}: allowed range {want}")
        self.fixed_commands = (speed.clone(), ratio.clone(), freq.clone())
        self.speed_cmd[:], self.ratio[:], self.freq[:] = self.fixed_commands
        self._update_swing()
        if hasattr(self, "_state"):  # refresh the observation's command inputs
            self._obs = self._observe(self._state)

    def clear_commands(self) -> None:
        """Return to sampled (training) commands."""
        self.fixed_commands = None

    def _sample(self, ids: torch.Tensor) -> None:
        # a new command starts its settling clock and its own settled error (an episode's end
        # judges the command it ended on, not the slower ones before it)
        self.cmd_age[ids] = 0
        self.ep_settled_err[ids], self.ep_settled_steps[ids] = 0.0, 0.0
        if self.fixed_commands is not None:
            s, r, f = self.fixed_commands
            self.speed_cmd[ids], self.ratio[ids], self.freq[ids] = s[ids], r[ids], f[ids]
            self.speed_target[ids], self.ramp_steps[ids] = s[ids], 0.0
            return
        c = self.cfg
        n = int(ids.numel())
        lo = c.speed_range[0]
        speed = lo + (self.speed_max - lo) * self._rand(n)
        band_lo = max(lo, self.speed_max - c.curriculum_band)
        band = band_lo + (self.speed_max - band_lo) * self._rand(n)
        speed = torch.where(self._rand(n) < c.frontier_prob, band, speed)
        speed = torch.where(self._rand(n) < c.zero_speed_prob, torch.zeros_like(speed), speed)
        r0, f0 = self.schedule(speed)
        u = 2 * self._rand(n, 2) - 1
        self.speed_target[ids] = speed
        self.ramp_steps[ids] = 0.0
        if c.ramp_prob > 0:  # (no draws otherwise: the random streams stay as they were)
            ramp = self._rand(n) < c.ramp_prob
            lo_s, hi_s = c.ramp_s
            steps = ((lo_s + (hi_s - lo_s) * self._rand(n)) / self.policy_dt).clamp(min=1.0)
            self.ramp_steps[ids] = torch.where(ramp, steps.round(), torch.zeros_like(steps))
        self._start_ramp(ids, torch.where(self.ramp_steps[ids] > 0, self.speed_cmd[ids], speed))
        self.ratio[ids] = (r0 + c.ratio_offset * u[:, 0]).clamp(*c.ratio_range)
        shift = c.slow_freq_shift * (1.0 - speed / c.slow_clock_speed).clamp(0.0, 1.0)
        self.freq[ids] = (f0 + shift + c.freq_offset * u[:, 1]).clamp(*c.freq_range)
        if c.stop_prob > 0:  # (no draws otherwise: the random streams stay as they were)
            self._sample_stops(ids)

    def _sample_stops(self, ids: torch.Tensor) -> None:
        """Turn a `stop_prob` share of the new commands of worlds `ids` into stop commands."""
        c, n = self.cfg, int(ids.numel())
        stop = self._rand(n) < c.stop_prob
        u = self._rand(n, 2)
        speed = c.stop_speed[0] + (c.stop_speed[1] - c.stop_speed[0]) * u[:, 0]
        freq = c.stop_freq[0] + (c.stop_freq[1] - c.stop_freq[0]) * u[:, 1]
        speed = torch.where(stop, speed, self.speed_target[ids])
        self.speed_target[ids] = speed
        ramped = self.ramp_steps[ids] > 0
        self._start_ramp(ids, torch.where(ramped, self.speed_cmd[ids], speed))
        self.ratio[ids] = torch.where(stop, self.schedule(speed)[0], self.ratio[ids])
        self.freq[ids] = torch.where(stop, freq, self.freq[ids])

    def _start_state(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        n = int(ids.numel())
        qpos, qvel, yaw = self._perturbed_nominal(n)
        # some worlds start already moving forward at a fraction of their command
        moving = self._rand(n) < self.cfg.init_speed_prob
        v0 = self.speed_target[ids] * self._rand(n) * moving
        if self.fixed_commands is None:  # a ramped command starts at the start speed
            self._start_ramp(ids, torch.where(self.ramp_steps[ids] > 0, v0, self.speed_cmd[ids]))
        qvel[:, 0] = v0 * torch.cos(yaw)
        qvel[:, 1] = v0 * torch.sin(yaw)
        return qpos, qvel

    def _reset_task(self, ids: torch.Tensor) -> None:
        self._sample(ids)
        self.phase[ids] = self._rand(int(ids.numel()))
        self.ep_speed_err[ids] = 0.0
        self.ep_speed[ids], self.ep_steps[ids] = 0.0, 0.0
        self._update_swing()

    def _update_swing(self) -> None:
        """In place, as the commands change: the step's state (and so the critic's swing
        inputs) then sees a command resampled after the reward, like its ratio and freq."""
        phis = clock.foot_phases(self.phase)
        self.swing.copy_(clock.swing_indicator(phis, self.ratio[:, None], self.cfg.kappa))

    def _advance(self) -> None:
        self.phase = clock.advance(self.phase, self.freq, self.policy_dt)
        self._update_swing()

    def _start_ramp(self, ids: torch.Tensor, start: torch.Tensor) -> None:
        """Set worlds `ids`' command to `start`, moving to the target over its ramp steps."""
        self.speed_cmd[ids] = start
        gap = (self.speed_target[ids] - start).abs()
        steps = self.ramp_steps[ids]
        self.speed_rate[ids] = torch.where(steps > 0, gap / steps.clamp(min=1.0), torch.inf)

    def _resample(self) -> None:
        if self.fixed_commands is not None:
            return
        # ramped commands move one step towards their target (a jump has already arrived)
        step = (self.speed_target - self.speed_cmd).clamp(-self.speed_rate, self.speed_rate)
        self.speed_cmd += step
        due = self._rand(self.num_envs) < self.cfg.resample_prob
        if bool(due.any()):
            self._sample(due.nonzero().squeeze(-1))
            self._update_swing()

    def _gait(self):
        return self.phase, self.ratio, self.freq, self.speed_cmd, self.swing

    def _task_obs(self) -> torch.Tensor:
        return torch.cat(
            [
                clock.clock_features(self.phase),
                self.ratio[:, None],
                self.freq[:, None],
                self.speed_cmd[:, None],
            ],
            dim=-1,
        )

    def _mirror_task_obs(self, x: torch.Tensor) -> torch.Tensor:
        # the mirrored robot's left foot runs the old right foot's phase: phi + 0.5
        return torch.cat([-x[..., 0:2], x[..., 2:]], dim=-1)

    # --- metrics and curriculum ----------------------------------------------------------------
    def _track(self, st, log: dict) -> None:
        err = (st.base_vel_h[:, 0] - self.speed_cmd).abs()
        self.ep_speed_err += err
        self.ep_speed += st.base_vel_h[:, 0]
        self.ep_steps += 1
        self.cmd_age += 1
        held = (self.cmd_age - self.ramp_steps) * self.policy_dt  # since a ramp arrived
        settled = (held >= self.cfg.curriculum_settle_s).float()
        self.ep_settled_err += err * settled
        self.ep_settled_steps += settled
        log["/metrics/speed_error"] = err.mean()
        log["/metrics/forward_speed"] = st.base_vel_h[:, 0].mean()
        log["/metrics/speed_max"] = torch.tensor(self.speed_max)
        log["/metrics/curriculum_score"] = torch.tensor(self.curriculum_score)
        log["/metrics/nonfinite_rewards"] = torch.tensor(float(self.manager.nonfinite_count))
        log["/metrics/clock_agreement"] = clock_agreement(st.swing, st.foot_force).mean()

    def task_state(self) -> dict:
        """Training progress to checkpoint (JSON-able): the curriculum level."""
        return {"speed_max": self.speed_max, "curriculum_score": self.curriculum_score}

    def load_task_state(self, state: dict) -> None:
        """Restore `task_state()` after a resume."""
        saved = float(state.get("speed_max", self.speed_max))
        floor = _curriculum_floor(self.cfg)
        top = self.cfg.speed_range[1]  # a narrower range on the resume wins over the saved level
        self.speed_max = min(max(saved, floor), top) if self.cfg.curriculum else self.speed_max
        self.curriculum_score = float(state.get("curriculum_score", 0.0)) if saved >= floor else 0.0

    def _log_episode_end(self, ids: torch.Tensor, timed_out: torch.Tensor, log: dict) -> None:
        # one value per episode (vectors): the trainer's means weigh every episode the same
        steps = self.ep_steps[ids].clamp(min=1.0)
        err = self.ep_speed_err[ids] / steps
        log["/metrics/episode_speed_error"] = err
        n_set = self.ep_settled_steps[ids]
        measured = n_set > 0
        if bool(measured.any()):
            log["/metrics/episode_settled_speed_error"] = (
                self.ep_settled_err[ids][measured] / n_set[measured]
            )
        c = self.cfg
        if not c.curriculum or self.fixed_commands is not None:
            return
        err = self.ep_settled_err[ids] / n_set.clamp(min=1.0)
        # the closed band [v_max - band, v_max] (band 0: the frontier draws at v_max itself)
        top = (self.speed_cmd[ids] >= self.speed_max - c.curriculum_band) & measured
        full = timed_out  # ran to the time limit: did not fall
        if bool(top.any()):
            # why promotion waits, over the episodes it judges (top band, settled): the fraction
            # that fell, and the settled error of those that ran the whole episode
            log["/metrics/curriculum_top_fell"] = (~full[top]).float()
            if bool((top & full).any()):
                log["/metrics/curriculum_top_error"] = err[top & full]
            good = ((err[top] < c.curriculum_error) & full[top]).float()
            # running score over recent top-speed episodes, so one lucky batch cannot promote
            k = good.numel()
            decay = 0.95 ** torch.arange(k - 1, -1, -1, dtype=torch.float32, device=good.device)
            self.curriculum_score = float(
                0.95**k * self.curriculum_score + 0.05 * (decay * good).sum()
            )
            if self.curriculum_score > 0.8 and self.speed_max < c.speed_range[1]:
                self.speed_max = min(self.speed_max + c.curriculum_step, c.speed_range[1])
                self.curriculum_score = 0.0
