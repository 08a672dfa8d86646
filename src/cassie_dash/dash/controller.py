"""The 100 m dash state machine, batched over trial worlds (one world per trial).

Stages (PRIOR_ART §1), each stage's start time logged per world (controller time, 0 = start):
  0 stand       the standing policy holds Cassie behind the start line for `stand_s`;
  1 accelerate  start signal: a world with a foot on or over the line (foot site x +
                FOOT_REACH >= 0) fails as a false start; the race clock starts; the running
                policy takes over at the start phase; the speed command ramps 0 -> `speed`
                over `accel_s` (gait inputs from the schedule at `speed`, or with
                `accel_gait='ramp'` at the ramped command);
  2 run         the command holds `speed`, gait from the schedule;
  3 decelerate  the pelvis crossed `distance`: the race clock stops (interpolated between policy
                steps); the command ramps from the one at the line (`speed`, or less if the
                line came during the start ramp) to 0 (stepping in place) over `decel_s`, then
                `settle_s` (stepping in place at the phases' `stop_freq` clock if set: the apex
                phases were measured at it);
  4 stop        stop signal: `immediate` switches to the standing policy at once; `apex` waits for
                a foot's apex phase; `apex-neg` commands `neg_speed` and waits at least `neg_min_s`
                and then for an apex (clock at `stop_freq` until the switch, if set); the
                standing policy then holds for `hold_s`.
A trial succeeds if no fall (the task's termination: height, tilt, non-foot contact) happens
and at the end both feet are loaded, the pelvis's mean speed over the last `still_window_s`
is below `still_speed` and both feet are past the line. Each policy's LSTM state is reset when
it takes over, for the switching worlds only. Per step the controller reads `env._state`
(base_pos, base_vel_h, foot_pos, foot_force).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import torch

from cassie_dash.dash.config import (
    DONE,
    EVENTS,
    REASONS,
    STAGES,
    STOP_STRATEGIES,
    DashConfig,
    strategy_codes,
)
from cassie_dash.dash.outcome import DashOutcome, DashRecord
from cassie_dash.dash.phases import GaitPhases
from cassie_dash.gait.schedule import FREQ_RANGE, GaitSchedule, resolve
from cassie_dash.learn.interface import check_interface
from cassie_dash.model.geometry import FOOT_REACH

RUN, STAND = 0, 1
"""Active policy codes (`DashController.mode`)."""
_EPS = 1e-6


def place_at_start(env: Any, x0: float, source: torch.Tensor | None = None) -> None:
    """Reset every world, then move the pelvis to x = x0, y = 0 at rest, facing down the track
    (start behind the line). The reset's hip-joint perturbations are kept (trials differ by
    them); its heading noise is not: a start turned by yaw would lengthen the course to
    100 / cos(yaw) m and carry the robot out of its lane.

    `source` (N,) optionally gives world i the start pose and, randomized, the robot of world
    source[i] (paired trials: the same start and robot meet every strategy or speed)."""
    env.reset()
    s = env.sim.read()
    n = env.num_envs
    qpos, qvel = s.qpos.clone(), torch.zeros_like(s.qvel)
    if source is not None:
        qpos = qpos[source]
        if env.cfg.randomization.enabled:
            pair_robots(env, source)
    qpos[:, 0], qpos[:, 1] = x0, 0.0
    qpos[:, 3:7] = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=qpos.dtype)  # heading 0 (+x)
    env.sim.reset(torch.arange(n), qpos, qvel, env.neutral.expand(n, 10))
    env.prev_base_vel = torch.zeros(n, 3)
    env._state = env._make_state(env.sim.read())
    env._obs = env._observe(env._state)


def pair_robots(env: Any, source: torch.Tensor) -> None:
    """Give world i the randomized robot of world source[i]: its model parameters (written to
    the simulator) and encoder offsets. Sensor noise stays per world, drawn every step."""
    params = {k: v[source.cpu()].clone() for k, v in env.params.items()}
    env.sim.randomize(torch.arange(env.num_envs, device=env.device), params)
    env.params = params
    env.encoder_offset = env.encoder_offset[source.to(env.encoder_offset.device)].clone()


class DashController:
    """Runs the five-stage dash on a RunTask-like env with a running and a standing policy."""

    def __init__(
        self,
        env: Any,
        run_policy: Any,
        stand_policy: Any,
        phases: GaitPhases,
        cfg: DashConfig | None = None,
        schedule: GaitSchedule | None = None,
        strategies: Sequence[str] | None = None,
        place_start: Callable[[Any, float], None] = place_at_start,
        record_world: int | None = None,
        speeds: Sequence[float] | None = None,
    ) -> None:
        n = env.num_envs
        cfg = cfg or DashConfig()
        if speeds is not None:  # per-world targets; each checked as DashConfig.speed is
            if len(speeds) != n:
                raise ValueError(f"speeds: {len(speeds)} given for {n} worlds")
            for v in sorted(set(speeds)):
                replace(cfg, speed=float(v))
            cfg = replace(cfg, speed=float(min(speeds)))  # the time-out of the slowest
        self.speed = torch.tensor(speeds if speeds is not None else [cfg.speed] * n).float()
        if hasattr(getattr(env, "cfg", None), "model"):  # each policy as it was trained
            for policy in (run_policy, stand_policy):
                check_interface(policy, env.cfg)
        self.env, self.run_policy, self.stand_policy = env, run_policy, stand_policy
        self.cfg, self.phases = cfg, phases
        self.schedule = schedule or resolve(cfg.schedule)
        names = list(strategies) if strategies is not None else [cfg.stop] * n
        if len(names) != n:
            raise ValueError(f"strategies: {len(names)} given for {n} worlds")
        self.strategy = strategy_codes(names)
        self.place_start = place_start
        self.record_world = record_world
        self.dt = float(env.policy_dt)
        self.apex = torch.tensor(phases.apex_phase, dtype=torch.float32)
        self.stage = torch.zeros(n, dtype=torch.long)
        self.mode = torch.full((n,), STAND, dtype=torch.long)
        self.failed = torch.zeros(n, dtype=torch.bool)
        self.reason = torch.zeros(n, dtype=torch.long)
        self.fell_stage = torch.full((n,), -1, dtype=torch.long)
        self.fall = torch.full((n, 2), float("nan"))
        self.failed_at = torch.full((n,), float("nan"))
        self.times = torch.full((n, len(EVENTS)), float("nan"))
        self.finish_time = torch.full((n,), float("nan"))
        self._at_line = torch.zeros(n)  # the speed command of the step that crossed the line
        self.success = torch.zeros(n, dtype=torch.bool)
        self._still_ref = torch.full((n, 2), float("nan"))  # pelvis xy at the window's start
        self._still_t = torch.full((n,), float("nan"))
        self.k = 0
        self._rec: dict[str, list[torch.Tensor]] = {f: [] for f in DashRecord.__annotations__}

    # --- helpers ---------------------------------------------------------------------------------
    @property
    def active(self) -> torch.Tensor:
        """(N,) worlds still in the dash (not finished, not failed)."""
        return (self.stage < DONE) & ~self.failed

    @property
    def done(self) -> bool:
        return not bool(self.active.any())

    def max_steps(self) -> int:
        """Upper bound on the steps of a dash (time-out, ramps, the longest apex wait, hold)."""
        c = self.cfg
        total = c.stand_s + c.race_limit_s + c.decel_s + c.settle_s + c.neg_min_s + c.hold_s
        return math.ceil((total + 1.0 / FREQ_RANGE[0]) / self.dt) + 10  # + slowest cycle

    def expected_steps(self) -> int:
        """Steps of a dash at the target speed (for progress bars)."""
        c = self.cfg
        race = c.distance / c.speed + 0.5 * c.accel_s  # the slowest world
        total = c.stand_s + race + c.decel_s + c.settle_s + c.neg_min_s + c.hold_s
        return math.ceil(total / self.dt)

    def _ev(self, name: str) -> torch.Tensor:
        return self.times[:, EVENTS.index(name)]

    def _set_ev(self, name: str, mask: torch.Tensor, t: float) -> None:
        self.times[mask, EVENTS.index(name)] = t

    def _switch(self, mask: torch.Tensor, mode: int) -> None:
        """Hand worlds `mask` to the running or standing policy (fresh LSTM state for them)."""
        if not bool(mask.any()):
            return
        self.mode[mask] = mode
        if mode == RUN:
            self.run_policy.reset(mask.clone())
            phase = self.env.phase.clone()
            phase[mask] = self.phases.start_phase
            self.env.phase = phase
        else:
            self.stand_policy.reset(mask.clone())

    def _fail(self, mask: torch.Tensor, reason: str, t: float) -> None:
        """Worlds `mask` fail at controller time t (the first failure's time is kept; a failed
        world steps on with the others, but nothing it does after t counts: `splits_of`)."""
        first = mask & ~self.failed
        self.failed_at[first] = t
        self.failed |= mask
        self.reason[mask] = REASONS.index(reason)

    def _at_apex(self, prev: torch.Tensor, now: torch.Tensor) -> torch.Tensor:
        """(N,) a foot passed its apex phase during the last step (left: phase, right: +0.5)."""
        feet_prev = torch.stack([prev, prev + 0.5], -1)
        feet_now = torch.stack([now, now + 0.5], -1)
        step = torch.remainder(feet_now - feet_prev, 1.0)
        to_apex = torch.remainder(self.apex - feet_prev, 1.0)
        return ((to_apex <= step) & (step > 0) & (step < 0.5)).any(-1)

    # --- the state machine ---------------------------------------------------------------------
    def start(self) -> None:
        """Place every world behind the line; the standing policy starts (stage 0)."""
        self.env.auto_reset = False
        self.place_start(self.env, self.cfg.start_x)
        self.run_policy.reset()
        self.stand_policy.reset()
        self._set_ev("stand", torch.ones_like(self.failed), 0.0)
        self._phase_prev = self.env.phase.clone()

    def _transitions(self, t: float) -> None:
        """Stage changes due at time t (in stage order, so zero-length stages chain)."""
        c, act = self.cfg, self.active
        go = act & (self.stage == 0) & (t >= c.stand_s - _EPS)
        if bool(go.any()):
            over = (self.env._state.foot_pos[:, :, 0] + FOOT_REACH >= 0.0).any(-1)
            self._fail(go & over, "false-start", t)
            go &= ~over
        self.stage[go] = 1
        self._set_ev("accelerate", go, t)
        self._switch(go, RUN)
        go = act & (self.stage == 1) & (t - self._ev("accelerate") >= c.accel_s - _EPS)
        self.stage[go] = 2
        self._set_ev("run", go, t)
        go = act & (self.stage == 3) & (t - self._ev("decelerate") >= c.decel_s + c.settle_s - _EPS)
        self.stage[go] = 4
        self._set_ev("stop", go, t)
        now = go & (self.strategy == STOP_STRATEGIES.index("immediate"))
        waiting = act & (self.stage == 4) & self._ev("switch").isnan() & ~now
        neg = self.strategy == STOP_STRATEGIES.index("apex-neg")
        min_wait = torch.where(neg, c.neg_min_s, 0.0)
        ready = t - self._ev("stop") >= min_wait - _EPS
        go = now | (waiting & ready & self._at_apex(self._phase_prev, self.env.phase))
        self._set_ev("switch", go, t)
        self._switch(go, STAND)
        held = t - self._ev("switch")
        window_start = max(0.0, c.hold_s - c.still_window_s)
        snap = act & (self.stage == 4) & self._still_t.isnan() & (held >= window_start - _EPS)
        if bool(snap.any()):
            self._still_ref[snap] = self.env._state.base_pos[snap, :2]
            self._still_t[snap] = t
        go = act & (self.stage == 4) & (held >= c.hold_s - _EPS)
        if bool(go.any()):
            self._judge(go, t)
            self.stage[go] = DONE
            self._set_ev("end", go, t)
        late = act & ((self.stage == 1) | (self.stage == 2))
        self._fail(late & (t - self._ev("accelerate") > c.race_limit_s), "timeout", t)

    def _judge(self, mask: torch.Tensor, t: float) -> None:
        """Success test at the end of the hold (time t) for worlds `mask`."""
        c, st = self.cfg, self.env._state
        past = (st.foot_pos[:, :, 0] > c.distance).all(-1) & (st.base_pos[:, 0] > c.distance)
        loaded = (st.foot_force[:, :, 2] > c.contact_force).all(-1)
        span = t - self._still_t
        net = (st.base_pos[:, :2] - self._still_ref).norm(dim=-1) / span.clamp(min=_EPS)
        speed = torch.where(span > _EPS, net, st.base_vel_h[:, :2].norm(dim=-1))  # horizontal
        still = speed < c.still_speed
        self._fail(mask & ~still, "moving", t)
        self._fail(mask & ~loaded, "contact", t)
        self._fail(mask & ~past, "short", t)
        self.success |= mask & past & loaded & still

    def _commands(self, t: float) -> torch.Tensor:
        """(N,) speed command for the step starting at time t."""
        c, stage = self.cfg, self.stage
        up = (t - self._ev("accelerate") + self.dt) / c.accel_s if c.accel_s > 0 else 1.0
        down = (t - self._ev("decelerate") + self.dt) / c.decel_s if c.decel_s > 0 else 1.0
        up = torch.nan_to_num(torch.as_tensor(up, dtype=torch.float32)).clamp(0.0, 1.0)
        down = torch.nan_to_num(torch.as_tensor(down, dtype=torch.float32)).clamp(0.0, 1.0)
        speed = torch.zeros(stage.shape[0])
        speed = torch.where(stage == 1, self.speed * up, speed)
        speed = torch.where(stage == 2, self.speed, speed)
        speed = torch.where(stage == 3, self._at_line * (1.0 - down), speed)
        neg = (stage == 4) & (self.strategy == STOP_STRATEGIES.index("apex-neg"))
        neg &= self._ev("switch").isnan()
        return torch.where(neg, torch.full_like(speed, c.neg_speed), speed)

    def _stop_gait(
        self, t: float, ratio: torch.Tensor, freq: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The gait inputs with the phases' stop gait (clock, ratio) after the deceleration ramp:
        the gait the apex phases were measured on, whatever the schedule."""
        f, r = self.phases.stop_freq, self.phases.stop_ratio
        if f is None:
            return ratio, freq
        on = (self.stage == 4) | (
            (self.stage == 3) & (t - self._ev("decelerate") >= self.cfg.decel_s - _EPS)
        )
        freq = torch.where(on, torch.full_like(freq, f), freq)
        if r is not None:
            ratio = torch.where(on, torch.full_like(ratio, r), ratio)
        return ratio, freq

    def step(self) -> None:
        """One policy step of every world."""
        env, t = self.env, self.k * self.dt
        self._transitions(t)
        speed = self._commands(t)
        gait_speed = speed.clamp(min=0.0)
        if self.cfg.accel_gait == "target":
            gait_speed = torch.where(self.stage == 1, self.speed, gait_speed)
        ratio, freq = self._stop_gait(t, *self.schedule(gait_speed))
        env.set_commands(speed, ratio, freq)  # also refreshes the observation (phase, commands)
        obs = env.get_observations()["policy"]
        run = self.mode == RUN
        action = torch.zeros(self.stage.shape[0], 10)
        with torch.no_grad():
            if bool(run.any()):
                action = torch.where(run[:, None], self.run_policy.act(obs), action)
            if bool((~run).any()):
                a = self.stand_policy.act(obs[:, :35])
                action = torch.where(run[:, None], action, a)
        x_prev = env._state.base_pos[:, 0].clone()
        self._phase_prev = env.phase.clone()
        stage_before, act = self.stage.clone(), self.active
        _, _, _, extras = env.step(action)
        st = env._state
        fell = act & extras["terminated"].bool()
        x, d = st.base_pos[:, 0], self.cfg.distance
        self.fell_stage[fell] = stage_before[fell]
        self.fall[fell, 0], self.fall[fell, 1] = t + self.dt, x[fell]
        self._fail(fell, "fell", t + self.dt)
        cross = self.active & ((self.stage == 1) | (self.stage == 2)) & (x_prev < d) & (x >= d)
        if bool(cross.any()):
            frac = ((d - x_prev) / (x - x_prev).clamp(min=1e-9)).clamp(0.0, 1.0)
            race = t + self.dt * frac - self._ev("accelerate")
            self.finish_time = torch.where(cross, race, self.finish_time)
            self._at_line = torch.where(cross, speed, self._at_line)
            self.stage[cross] = 3
            self._set_ev("decelerate", cross, t + self.dt)
        self.k += 1
        self._record(t + self.dt, st, speed, stage_before)

    def _record(self, t: float, st: Any, cmd: torch.Tensor, stage: torch.Tensor) -> None:
        r = self._rec
        r["time"].append(torch.tensor(t))
        r["x"].append(st.base_pos[:, 0].clone())
        r["speed"].append(st.base_vel_h[:, 0].clone())
        r["cmd"].append(cmd.clone())
        r["stage"].append(stage.clone())
        r["mode"].append(self.mode.clone())
        if self.record_world is not None:
            r["qpos"].append(self.env.sim.read().qpos[self.record_world].clone())

    def run(self, progress: bool = False) -> DashOutcome:
        """Start, step until every world has finished or failed, and collect the outcome."""
        from rich.progress import Progress

        self.start()
        limit = self.max_steps()
        with Progress(disable=not progress, transient=True) as bar:
            expected = self.expected_steps()
            task = bar.add_task("dash", total=expected)
            while not self.done and self.k < limit:
                self.step()
                if self.k % 20 == 0 and not self.done:
                    stage = _stage_name(int(self.stage[self.active].min()))
                    bar.update(task, completed=min(self.k, expected), description=f"dash: {stage}")
        self._fail(self.active, "timeout", self.k * self.dt)
        return self.outcome()

    def outcome(self) -> DashOutcome:
        r = self._rec
        rec = None
        if r["time"]:
            rec = DashRecord(
                **{k: torch.stack(v) for k, v in r.items() if k != "qpos"},
                qpos=torch.stack(r["qpos"]) if r["qpos"] else None,
            )
        return DashOutcome(
            success=self.success & ~self.failed,
            finish_time=self.finish_time.clone(),
            times=self.times.clone(),
            fell_stage=self.fell_stage.clone(),
            fall=self.fall.clone(),
            failed_at=self.failed_at.clone(),
            reason=self.reason.clone(),
            strategy=self.strategy.clone(),
            speed=self.speed.clone(),
            distance=self.cfg.distance,
            record=rec,
        )


def _stage_name(code: int) -> str:
    return STAGES[code] if 0 <= code < DONE else "done"
