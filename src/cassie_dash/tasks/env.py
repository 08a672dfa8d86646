"""`CassieEnv`: the batched task core shared by running and standing (rsl_rl `VecEnv` contract).

Order of operations inside one policy step (`step`):
  1. sanitize and clip the action; PD targets = neutral + action; write them to the simulator;
     kick the pelvis of the worlds whose push is due (`PushConfig`, training only);
  2. step `substeps` physics steps (PD and physics inside the model, one C call);
  3. read sensors; advance the gait clock by freq * dt (task hook `_advance`);
  4. build the `TaskState`; reward (manager), terminations (a fall subtracts `fall_penalty`),
     time-outs;
  5. per-episode metrics of the worlds that finished (task hook `_log_episode_end`), before
     any command changes, so each episode is judged on the command it ran;
  6. resample commands / gait parameters where due (task hook `_resample`);
  7. reset finished worlds (randomize dynamics, restore a start state), re-read, and build the
     observations, so a reset world's first observation is its new state.
Subclasses supply the start states, the reward terms and the task part of the observation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from tensordict import TensorDict

from cassie_dash.checks import check_ranges
from cassie_dash.model.constants import NOMINAL_QPOS
from cassie_dash.model.mjcf import ModelConfig
from cassie_dash.sim.backend import SimBackend, SimState
from cassie_dash.sim.randomize import RandomizationConfig, sample_params
from cassie_dash.tasks.manager import RewardManager, TermWeight
from cassie_dash.tasks.push import PushConfig, Pusher
from cassie_dash.tasks.state import SensorIndex, TaskState, build_state, yaw_quat
from cassie_dash.tasks.terms import observations as obs_terms
from cassie_dash.tasks.terms import terminations as term

POLICY_DT = 0.025
"""The policy step [s] (40 Hz) every policy acts at: ``substeps x model.timestep`` in training
(12 x 25/12 ms) and in evaluation, the gait search, the mechanics and the dash (50 x 0.5 ms)."""

HIP_QPOS_IDX = (7, 8, 9, 21, 22, 23)
"""qpos of hip roll, yaw, pitch of both legs."""


@dataclass(frozen=True)
class NoiseConfig:
    """Per-step Gaussian sensor noise on the actor's observation (sigmas)."""

    enabled: bool = True
    """Master switch (off in evaluation)."""
    orientation: float = 0.02
    """Quaternion components [-]."""
    gyro: float = 0.03
    """Angular velocity [rad/s]."""
    motor_pos: float = 0.01
    """Motor and passive joint positions [rad]."""
    motor_vel: float = 0.03
    """Motor and passive joint velocities [rad/s]."""


ACTION_CLIP_MAX = 3.2
"""Largest allowed action clip [rad]; evaluation envs use it and leave the bound to the
policy (`learn.policy.PolicyNet`), which carries the clip it was trained with."""


@dataclass(frozen=True)
class EnvConfig:
    """What every Cassie task shares: worlds, timing, actions, noise, terminations."""

    num_envs: int = 64
    """Number of parallel worlds."""
    nthread: int = 2
    """Simulator threads."""
    seed: int = 0
    """Seed of the task's torch.Generator (commands, resets, noise, randomization)."""
    substeps: int = 50
    """Physics steps per policy step; ``substeps x model.timestep`` must be the 25 ms policy
    step (`POLICY_DT`): 50 x 0.5 ms at the 2 kHz of evaluation, 12 x 25/12 ms in training."""
    episode_steps: int = 300
    """Time limit [policy steps]; reaching it is a time-out, not a termination."""
    action_clip: float = 1.0
    """Bound on each action (PD target offset from neutral) [rad]. A policy keeps the bound it
    was trained with (`learn.policy.PolicyNet`); the running campaign trains with 3 (at 1 the
    hip-pitch PD cannot reach the motor's torque, at 2 the outputs still sat at the bound;
    docs/TRAINING.md sessions 6-7)."""
    min_height: float = 0.65
    """Fall: pelvis below this height [m]."""
    max_tilt_deg: float = 25.0
    """Fall: |roll| or |pitch| above this [deg]."""
    terminate_on_nonfoot_contact: bool = True
    """Fall: any geom but a foot touches the floor."""
    fall_penalty: float = 0.0
    """Subtracted from the reward of the step on which a world falls, outside the manager's
    [0, 1] kernel sum. With positive rewards alone a fall costs only the lost future reward,
    which the discount shrinks to about a second of running (docs/TRAINING.md, session 9) [-]."""
    model: ModelConfig = field(default_factory=ModelConfig)
    """The MJCF build options (physics step, springs, gains, delay)."""
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    """Dynamics randomization at reset."""
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    """Actor observation noise."""
    push: PushConfig = field(default_factory=PushConfig)
    """Random velocity kicks to the pelvis (off by default and in evaluation)."""

    def __post_init__(self) -> None:
        checks = {
            "seed": (self.seed, 0, 2**63 - 1),  # what torch.Generator.manual_seed takes
            "num_envs": (self.num_envs, 1, 1_000_000),
            "nthread": (self.nthread, 1, 1024),
            "substeps": (self.substeps, 1, 1000),
            "episode_steps": (self.episode_steps, 1, 10_000_000),
            "action_clip": (self.action_clip, 1e-6, ACTION_CLIP_MAX),
            "min_height": (self.min_height, 0.0, 1.0),
            "max_tilt_deg": (self.max_tilt_deg, 1.0, 90.0),
            "fall_penalty": (self.fall_penalty, 0.0, 1000.0),
        }
        for k in ("orientation", "gyro", "motor_pos", "motor_vel"):  # NaN would zero a block
            checks[f"noise.{k}"] = (getattr(self.noise, k), 0.0, 10.0)
        check_ranges(type(self).__name__, checks)


class CassieEnv:
    """Batched Cassie task on a `SimBackend`; subclasses define the task."""

    num_actions = 10
    task_obs_dim = 0
    task_obs_names: tuple[tuple[str, int], ...] = ()

    def __init__(self, cfg: EnvConfig, sim: SimBackend | None = None):
        self.cfg = cfg
        # The weights' term names are the task's: checked before a simulator is built for them.
        self.manager = RewardManager(self.reward_terms(), self.reward_weights())
        if sim is None:
            from cassie_dash.sim.cpu import CpuSim

            sim = CpuSim(cfg.num_envs, cfg.nthread, cfg.model)
        if sim.num_worlds != cfg.num_envs:
            raise ValueError(f"sim has {sim.num_worlds} worlds, cfg.num_envs={cfg.num_envs}")
        self.sim = sim
        self.num_envs = cfg.num_envs
        self.device = sim.device
        self.max_episode_length = cfg.episode_steps
        self.policy_dt = cfg.substeps * sim.physics_dt
        self.gen = torch.Generator().manual_seed(cfg.seed)
        self.auto_reset = True
        n = self.num_envs
        self.idx = SensorIndex.default(self.device)
        dev = self.device
        self.neutral = torch.tensor(cfg.model.neutral, dtype=torch.float32, device=dev)
        self.nominal_qpos = torch.tensor(NOMINAL_QPOS, dtype=torch.float32, device=dev)
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=dev)
        self.action = torch.zeros(n, 10, device=dev)
        self.last_action = torch.zeros(n, 10, device=dev)
        self.prev_base_vel = torch.zeros(n, 3, device=dev)
        self.encoder_offset = torch.zeros(n, 10, device=dev)
        self.heading = torch.zeros(n, device=dev)
        self.ep_return = torch.zeros(n, device=dev)
        self._nbody, self._nv = sim_sizes(sim)
        self.params = sample_params(
            RandomizationConfig(enabled=False), n, self._nbody, self._nv, self.gen
        )  # kept on the CPU generator's device; moved with `.to` where the device needs them
        self.pusher = Pusher(cfg.push, n, self.policy_dt, self.gen)
        self._init_task_buffers()
        self._reset(torch.arange(n, device=dev))
        self._state = self._make_state(self.sim.read())
        self._obs = self._observe(self._state)

    def _rand(self, *shape: int) -> torch.Tensor:
        """U[0, 1) from the task's seeded CPU generator, on the task's device."""
        return torch.rand(shape, generator=self.gen).to(self.device)

    # --- hooks for tasks ------------------------------------------------------------------
    def reward_terms(self) -> dict:
        raise NotImplementedError

    def reward_weights(self) -> dict[str, TermWeight]:
        raise NotImplementedError

    def _init_task_buffers(self) -> None:
        """Allocate the task's own (N, ...) buffers."""

    def _start_state(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(n, nq) qpos and (n, nv) qvel to reset worlds `ids` to."""
        raise NotImplementedError

    def _reset_task(self, ids: torch.Tensor) -> None:
        """Sample the task's commands for freshly reset worlds."""

    def _advance(self) -> None:
        """Advance task time (the gait clock) by one policy step."""

    def _resample(self) -> None:
        """Resample commands where due (after the reward of this step)."""

    def _gait(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """(phase, ratio, freq, speed command, swing (N, 2)) of every world."""
        n = self.num_envs
        z = torch.zeros(n, device=self.device)
        return z, z, z, z, torch.zeros(n, 2, device=self.device)

    def _task_obs(self) -> torch.Tensor:
        """(N, task_obs_dim) appended to the actor's robot state."""
        return torch.zeros(self.num_envs, 0, device=self.device)

    def _log_episode_end(self, ids: torch.Tensor, timed_out: torch.Tensor, log: dict) -> None:
        """Add per-episode metrics for worlds `ids` that just finished (`timed_out`: (len(ids),)
        bool, ran to the time limit rather than falling), as vectors of one value per episode."""

    # --- VecEnv contract -------------------------------------------------------------------
    @property
    def obs_dim(self) -> int:
        return obs_terms.ROBOT_STATE_DIM + self.task_obs_dim

    def obs_layout(self) -> list[tuple[str, int]]:
        """Names and sizes of the actor observation blocks, in order."""
        return list(obs_terms.ROBOT_STATE_LAYOUT) + list(self.task_obs_names)

    def get_observations(self) -> TensorDict:
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        want = (self.num_envs, self.num_actions)
        if tuple(actions.shape) != want:  # before any state moves
            raise ValueError(f"actions of shape {tuple(actions.shape)}: want {want}")
        # 1. clip; targets = neutral + action
        a = torch.nan_to_num(actions.detach().to(self.device, torch.float32), nan=0.0)
        a = a.clamp(-self.cfg.action_clip, self.cfg.action_clip)
        self.last_action = self.action
        self.action = a
        self.sim.set_targets(self.neutral + a)
        kick = self.pusher.step()
        if kick is not None:
            self.sim.push(kick[0].to(self.device), kick[1].to(self.device))
        # 2. physics
        sim_state = self.sim.step(self.cfg.substeps)
        # 3. clock
        self._advance()
        # 4. reward, terminations, time-outs
        st = self._make_state(sim_state)
        self.prev_base_vel = sim_state.sensors["pelvis-linvel"].clone()
        reward, log = self.manager.compute(st)
        fell = self.terminated(st, log)
        reward = torch.where(st.diverged, torch.zeros_like(reward), reward)
        if self.cfg.fall_penalty > 0:
            reward = reward - self.cfg.fall_penalty * fell.float()
        self.episode_length_buf += 1
        self.ep_return += reward
        time_out = (self.episode_length_buf >= self.max_episode_length) & ~fell
        self._track(st, log)
        dones = fell | time_out
        log["/metrics/fall_rate"] = fell.float().mean()
        log["/metrics/diverged"] = st.diverged.float().sum()
        ids = dones.nonzero().squeeze(-1) if self.auto_reset and bool(dones.any()) else None
        if ids is not None:  # 5. the finished episodes' metrics, on the commands they ran
            self._log_episode_end(ids, time_out[ids], log)
            log["/metrics/episode_return"] = self.ep_return[ids]  # one value per episode
        # 6. commands
        self._resample()
        # 7. resets, then observations
        if ids is not None:
            self._reset(ids)
            st = self._make_state(self.sim.read())
        self._state = st
        self._obs = self._observe(st)
        extras = {"time_outs": time_out, "log": log, "terminated": fell}
        return self._obs, reward, dones, extras

    def termination_terms(self, st: TaskState) -> dict[str, torch.Tensor]:
        """Each fall condition separately, (N,) bool (logged per cause)."""
        c = self.cfg
        terms = {
            "too_low": term.too_low(st, c.min_height),
            "tilted": term.tilted(st, c.max_tilt_deg),
            "nonfinite": term.nonfinite(st),
        }
        if c.terminate_on_nonfoot_contact:
            terms["nonfoot_contact"] = term.nonfoot_contact(st)
        return terms

    def terminated(self, st: TaskState, log: dict | None = None) -> torch.Tensor:
        """Any fall condition; with `log`, the per-step rate of each cause is logged."""
        terms = self.termination_terms(st)
        if log is not None:
            for name, hit in terms.items():
                log[f"/termination/{name}"] = hit.float().mean()
        return torch.stack(list(terms.values())).any(0)

    def reset(self) -> TensorDict:
        """Reset every world; returns the observations."""
        self._reset(torch.arange(self.num_envs, device=self.device))
        self._state = self._make_state(self.sim.read())
        self._obs = self._observe(self._state)
        return self._obs

    # --- internals -------------------------------------------------------------------------
    def _perturbed_nominal(
        self, n: int, joint_noise: float = 0.05, yaw_noise: float = 0.1
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(qpos, qvel, yaw) of `n` nominal stands with uniform noise on the hip joints (they are
        outside the closed loops, so the loops stay closed) and on the heading."""
        qpos = self.nominal_qpos.expand(n, -1).clone()
        hips = list(HIP_QPOS_IDX)
        qpos[:, hips] += joint_noise * (2 * self._rand(n, len(hips)) - 1)
        yaw = yaw_noise * (2 * self._rand(n) - 1)
        qpos[:, 3:7] = yaw_quat(yaw)
        return qpos, torch.zeros(n, self.sim.model.nv, device=self.device), yaw

    def _track(self, st: TaskState, log: dict) -> None:
        """Per-step metrics (subclasses extend)."""

    def _reset(self, ids: torch.Tensor) -> None:
        n = int(ids.numel())
        if n == 0:
            return
        rc = self.cfg.randomization
        new = sample_params(rc, n, self._nbody, self._nv, self.gen)
        cpu_ids = ids.cpu()
        for k, v in new.items():
            if k not in self.params:  # an optional knob (delay): first drawn here
                self.params[k] = torch.zeros((self.num_envs, *v.shape[1:]), dtype=v.dtype)
            self.params[k][cpu_ids] = v
        self.sim.randomize(ids, new)
        self._reset_task(ids)  # commands first: a start state may depend on them
        qpos, qvel = self._start_state(ids)
        self.sim.reset(ids, qpos, qvel, self.neutral.expand(n, 10))
        off = rc.encoder_offset if rc.enabled else 0.0
        self.encoder_offset[ids] = off * (2 * self._rand(n, 10) - 1)
        self.episode_length_buf[ids] = 0
        self.action[ids] = 0.0
        self.last_action[ids] = 0.0
        self.prev_base_vel[ids] = qvel[:, 0:3]
        self.ep_return[ids] = 0.0
        self.pusher.reset(ids)

    def _make_state(self, sim_state: SimState) -> TaskState:
        phase, ratio, freq, speed, swing = self._gait()
        return build_state(
            sim_state,
            self.idx,
            prev_base_vel=self.prev_base_vel,
            policy_dt=self.policy_dt,
            action=self.action,
            last_action=self.last_action,
            phase=phase,
            ratio=ratio,
            freq=freq,
            speed_cmd=speed,
            heading=self.heading,
            swing=swing,
        )

    def _observe(self, st: TaskState) -> TensorDict:
        nc = self.cfg.noise
        noise = None
        if nc.enabled:
            scales = (nc.orientation, nc.gyro, nc.motor_pos, nc.motor_vel)
            noise = obs_terms.noise_sample(self.num_envs, scales, self.gen).to(self.device)
        clean = obs_terms.robot_state(st)
        actor_robot = obs_terms.robot_state(st, noise, self.encoder_offset)
        task = self._task_obs()
        actor = torch.cat([actor_robot, task], dim=-1)
        critic = torch.cat([clean, task, obs_terms.privileged(st), self._param_obs()], dim=-1)
        for t in (actor, critic):  # NaN never reaches the learner
            torch.nan_to_num_(t, nan=0.0, posinf=0.0, neginf=0.0)
        return TensorDict({"policy": actor, "critic": critic}, batch_size=[self.num_envs])

    def _param_obs(self) -> torch.Tensor:
        """(N, 4) privileged randomization summary: friction, pelvis mass, mean kp, efficiency."""
        p = {k: v.to(self.device) for k, v in self.params.items()}
        return torch.stack(
            [
                p["friction_scale"],
                p["mass_scale"][:, 1],
                p["kp_scale"].mean(-1),
                p["torque_efficiency"].mean(-1),
            ],
            dim=-1,
        )

    def mirror_obs(self, group: str, x: torch.Tensor) -> torch.Tensor:
        """Left/right mirror of an observation group (an involution)."""
        r = obs_terms.ROBOT_STATE_DIM
        t = r + self.task_obs_dim
        robot = obs_terms.mirror_robot_state(x[..., :r])
        task = self._mirror_task_obs(x[..., r:t])
        if group == "policy":
            return torch.cat([robot, task], dim=-1)
        if group == "critic":
            p = t + obs_terms.PRIVILEGED_DIM
            priv = obs_terms.mirror_privileged(x[..., t:p])
            return torch.cat([robot, task, priv, x[..., p:]], dim=-1)
        raise ValueError(f"unknown observation group {group!r}; groups: 'policy', 'critic'")

    def _mirror_task_obs(self, x: torch.Tensor) -> torch.Tensor:
        return x

    def mirror_actions(self, a: torch.Tensor) -> torch.Tensor:
        from cassie_dash.model.mirror import mirror_motors

        return mirror_motors(a)


def sim_sizes(sim: SimBackend) -> tuple[int, int]:
    """(nbody, nv) of the simulated model."""
    model = getattr(sim, "model", None)
    if model is None:
        raise ValueError("the simulator backend must expose its MuJoCo `model`")
    return int(model.nbody), int(model.nv)
