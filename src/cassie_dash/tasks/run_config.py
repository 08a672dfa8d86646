"""The running task's configuration: commands, curriculum, clock and reward weights.

Every field is validated on construction, so a bad value fails with its name and allowed range
before any world is built; the reward weights' term names, which the task defines, are checked
when the task builds its reward manager, before its simulator. The task itself is
`cassie_dash.tasks.run.RunTask`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from cassie_dash.gait.schedule import FREQ_RANGE, RATIO_RANGE
from cassie_dash.tasks.env import EnvConfig
from cassie_dash.tasks.manager import TermWeight


def default_run_weights() -> dict[str, TermWeight]:
    """The clock reward of PRIOR_ART §3 with speed tracking strengthened (docs/TRAINING.md,
    run 1b: with the original weights the policy learns to stand at every command) and the
    linear variant's swing-foot height term (run 1d: it makes stepping pay)."""
    return {
        "forward_speed": TermWeight(0.45, 1.0),
        "lateral_speed": TermWeight(0.05, 2.0),
        "orientation": TermWeight(0.10, 30.0),
        "swing_force_left": TermWeight(0.05, 0.01),
        "swing_force_right": TermWeight(0.05, 0.01),
        "stance_speed_left": TermWeight(0.05, 1.0),
        "stance_speed_right": TermWeight(0.05, 1.0),
        "pelvis_acceleration": TermWeight(0.05, 0.01),
        "action_change": TermWeight(0.05, 8.0),
        "torque": TermWeight(0.05, 1.0),
        "foot_orientation": TermWeight(0.0, 10.0),
        "swing_height_left": TermWeight(0.075, 200.0),
        "swing_height_right": TermWeight(0.075, 200.0),
        "slow_swing_force_left": TermWeight(0.0, 0.01),
        "slow_swing_force_right": TermWeight(0.0, 0.01),
        "speed_shortfall": TermWeight(0.0, 0.5),
    }


@dataclass(frozen=True)
class RunTaskConfig(EnvConfig):
    """The running task."""

    speed_range: tuple[float, float] = (0.0, 5.0)
    """Forward speed command range [m/s] (forward only)."""
    resample_prob: float = 1.0 / 150.0
    """Per-step probability of drawing a new command within an episode [-]."""
    ratio_offset: float = 0.2
    """Half-width of the swing-ratio sampling box around the schedule [-]."""
    freq_offset: float = 0.625
    """Half-width of the frequency sampling box around the schedule [Hz]."""
    ratio_range: tuple[float, float] = RATIO_RANGE
    """Valid swing ratios (clip) [-]."""
    freq_range: tuple[float, float] = FREQ_RANGE
    """Valid stride frequencies (clip) [Hz]."""
    kappa: float = 100.0
    """Von Mises concentration of the clock indicator edges [-]."""
    curriculum: bool = True
    """Grow the top of the speed range as tracking improves (starts at `curriculum_start`)."""
    curriculum_start: float = 1.5
    """Initial top command speed under the curriculum [m/s] (the bottom of `speed_range` where
    that is higher); on a resume the checkpoint's
    level is kept unless this is higher (`--task.curriculum-start 5` opens the whole range to
    a resumed run whose promotions have stalled)."""
    curriculum_step: float = 0.25
    """Increase of the top speed per promotion [m/s]."""
    curriculum_error: float = 0.35
    """Promote when the mean speed error of episodes near the top speed is below this [m/s]."""
    curriculum_settle_s: float = 2.0
    """Promotion judges an episode only once its last command has been held this long, as the
    evaluation does: episodes start slower than their command and commands change mid-episode,
    and the ramp to a higher command alone would keep the whole-episode error high. An episode
    that ends sooner (a fall within this time included) is not judged either way [s]."""
    curriculum_band: float = 0.75
    """Width of the top band [v_max - band, v_max] whose episodes judge promotion [m/s]."""
    frontier_prob: float = 0.3
    """Probability that a speed command is drawn from the top band instead of U[0, v_max]: the
    frontier of the curriculum gets more experience than its share of the range [-]."""
    init_speed_prob: float = 0.8
    """Probability that a reset starts the pelvis moving at a fraction of the command [-]."""
    zero_speed_prob: float = 0.1
    """Probability that a sampled speed command is exactly 0 (stepping in place: the dash
    starts and ends there, and U[0, v_max] alone rarely draws it once v_max grows) [-]."""
    stop_prob: float = 0.0
    """Probability that a sampled command is a stop command instead: a speed from `stop_speed`
    on a clock from `stop_freq`, the conditions in which the dash hands the robot to the
    standing policy (stepping in place on a quick clock, `apex-neg` at a small backward
    command) and which forward-only commands on the schedule's clock never show [-]."""
    stop_speed: tuple[float, float] = (-0.2, 0.0)
    """Range of the stop commands' speeds [m/s], within [-1, 0]."""
    stop_freq: tuple[float, float] = (2.2, 2.8)
    """Range of the stop commands' stride frequencies [Hz] (the dash's stop clock: 2.5 Hz)."""
    ramp_prob: float = 0.0
    """Probability that a new speed command is reached by a linear ramp instead of a jump; a
    ramped reset starts the command at the start speed. The evaluation and the dash ramp their
    commands, and their randomized falls cluster at the end of the ramp (docs/TRAINING.md,
    session 8) [-]."""
    ramp_s: tuple[float, float] = (0.5, 3.0)
    """Range of the ramp durations, drawn uniformly per command [s]."""
    slow_clock_speed: float = 2.0
    """Speed command [m/s] at which the `slow_swing_force` terms and `slow_freq_shift` have
    faded out to 0."""
    slow_freq_shift: float = 0.0
    """Shift of the centre of the frequency sampling box for slow commands [Hz], full at 0 m/s
    and faded linearly to 0 at `slow_clock_speed`. A curriculum lever: the policy phase-locks
    to a clock near its own stepping rate, so slow clocks start there and are walked down to
    the schedule (docs/TRAINING.md, session 14)."""
    weights: dict[str, TermWeight] = field(default_factory=default_run_weights)
    """Reward terms: weight and kernel scale per term name."""

    def __post_init__(self) -> None:
        super().__post_init__()
        lo, hi = self.speed_range
        if not (0.0 <= lo <= hi <= 10.0):
            raise ValueError(f"RunTaskConfig.speed_range={self.speed_range}: need 0<=lo<=hi<=10")
        rlo, rhi = self.ratio_range
        if not (0.0 < rlo <= rhi < 1.0):
            raise ValueError(f"RunTaskConfig.ratio_range={self.ratio_range}: within (0, 1)")
        flo, fhi = self.freq_range
        if not (0.0 < flo <= fhi):
            raise ValueError(f"RunTaskConfig.freq_range={self.freq_range}: need 0 < lo <= hi")
        for name in (
            "ratio_offset",
            "freq_offset",
            "resample_prob",
            "init_speed_prob",
            "zero_speed_prob",
            "frontier_prob",
            "ramp_prob",
            "stop_prob",
            "curriculum_band",
        ):
            v, hi = getattr(self, name), (1.0 if name.endswith("prob") else 2.0)
            if not (0.0 <= v <= hi):
                raise ValueError(f"RunTaskConfig.{name}={v}: allowed range [0, {hi:g}]")
        episode_s = self.episode_steps * self.substeps * self.model.timestep
        if not 0.0 <= self.curriculum_settle_s <= episode_s:
            raise ValueError(
                f"RunTaskConfig.curriculum_settle_s={self.curriculum_settle_s}: allowed range "
                f"[0, episode length {episode_s:g} s]"
            )
        if not (0.0 < self.ramp_s[0] <= self.ramp_s[1] <= 30.0):
            raise ValueError(f"RunTaskConfig.ramp_s={self.ramp_s}: need 0 < lo <= hi <= 30 s")
        if not 0.0 < self.slow_clock_speed <= 10.0:
            raise ValueError(
                f"RunTaskConfig.slow_clock_speed={self.slow_clock_speed}: allowed (0, 10] m/s"
            )
        if not -2.0 <= self.slow_freq_shift <= 2.0:
            raise ValueError(
                f"RunTaskConfig.slow_freq_shift={self.slow_freq_shift}: allowed [-2, 2] Hz"
            )
        if not -1.0 <= self.stop_speed[0] <= self.stop_speed[1] <= 0.0:
            raise ValueError(f"RunTaskConfig.stop_speed={self.stop_speed}: need -1<=lo<=hi<=0")
        if not FREQ_RANGE[0] <= self.stop_freq[0] <= self.stop_freq[1] <= FREQ_RANGE[1]:
            raise ValueError(
                f"RunTaskConfig.stop_freq={self.stop_freq}: need {FREQ_RANGE[0]}<=lo<=hi<="
                f"{FREQ_RANGE[1]} Hz"
            )
        for name, (low, high) in {
            "curriculum_start": (0.0, 10.0),
            "curriculum_step": (1e-3, 5.0),
            "curriculum_error": (1e-3, 10.0),
        }.items():
            v = getattr(self, name)
            if not low <= v <= high:
                raise ValueError(f"RunTaskConfig.{name}={v}: allowed range [{low:g}, {high:g}]")
        if not 0.0 < self.kappa < math.inf:  # NaN or inf: NaN swing indicators
            raise ValueError(f"RunTaskConfig.kappa={self.kappa}: allowed range (0, inf)")
