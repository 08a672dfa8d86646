"""Configuration and vocabulary of the 100 m dash: stages, events, stop strategies, failure
reasons and the `DashConfig` of the state machine (`controller.DashController`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from cassie_dash.checks import check_ranges

STAGES = ("stand", "accelerate", "run", "decelerate", "stop")
"""The five stages, in order; index = stage code. `DONE` follows."""
DONE = len(STAGES)
EVENTS = ("stand", "accelerate", "run", "decelerate", "stop", "switch", "end")
"""Columns of `DashOutcome.times`: the five stage starts, the standing takeover, the end."""
STOP_STRATEGIES = ("immediate", "apex", "apex-neg")
ACCEL_GAITS = ("ramp", "target")
REASONS = ("", "fell", "timeout", "short", "contact", "moving", "false-start")
"""Failure reasons (code = index): none, fell, never finished, a foot not past the line, a foot
unloaded at the end, pelvis still moving at the end, a foot on or over the start line at the
start signal."""


MAX_RACE_RANGE = (0.1, 3600.0)
"""Allowed `DashConfig.max_race_s` [s], given or derived."""


@dataclass(frozen=True)
class DashConfig:
    """The dash: target speed, stop strategy and the timing of the five stages."""

    speed: float = 4.0
    """Target speed command [m/s], in (0, 5] (the running policy's training range)."""
    stop: str = "apex"
    """Stop strategy: 'immediate', 'apex' or 'apex-neg'. Default 'apex': with the session 27
    pair (62500 + stand 12, docs/RESULTS.md) 25/25 at 4 and at 5 m/s ('immediate' 25/25 and
    25/25, 'apex-neg', the paper's best, 22/25 and 25/25); on 100 randomized robots at 5 m/s
    (session 35, paired) 89/100 against 85 and 83, no pair different beyond chance (McNemar p
    >= 0.33). Re-run `--study-stop` whenever a policy changes: the ranking has changed with the
    policies before."""
    schedule: str = "hand"
    """Gait schedule: 'hand', 'optimized' (cubic fit), 'table' (per-speed top-5 means) or a
    schedule JSON file."""
    distance: float = 100.0
    """Finish line: pelvis x [m]."""
    start_x: float = -0.2
    """Pelvis start x [m]. Both feet must be wholly behind the start line (x = 0) at the start
    signal, or the trial fails as a false start. -0.2: over 25 reset poses, with and without
    randomization, a foot's centre ends the standing stage at most 0.045 m ahead of this
    (reset hip perturbations and the shipped standing policy's drift) and the foot reaches 0.1 m
    beyond its centre, so the feet stay >= 5 cm behind the line (docs/RESULTS.md, session 19;
    -0.5 before, 0.4 m behind the line)."""
    stand_s: float = 2.0
    """Stage 1: standing before the start signal [s]."""
    accel_s: float = 1.0
    """Stage 2: duration of the linear speed-command ramp 0 -> speed [s]. Default 1.0: 25
    perturbed trials at 5 m/s with session 18's policies (docs/RESULTS.md, session 19) all
    succeed at every ramp tried and finish in a median 22.13 / 21.97 / 21.93 / 22.04 s with
    0 / 0.5 / 1 / 2 s: the start is limited by the policy's own acceleration, and a step
    command (in its training, as are ramps) starts slower than a 1 s ramp. 2.0 before."""
    accel_gait: str = "target"
    """Stage 2: gait inputs during the ramp: 'target' (the schedule at the target speed from the
    start signal on, as `eval run` ramps) or 'ramp' (the schedule at the ramped command).
    Default 'target': 25 perturbed trials of session 9's policies (docs/RESULTS.md, session 9)
    finish 0.08-0.10 s faster (median 22.04 vs 22.14 s at 5 m/s, 25.91 vs 25.99 s at 4) and
    succeed as often or more (25 vs 21 and 24 vs 23 of 25)."""
    decel_s: float = 4.0
    """Stage 4: duration of the linear ramp speed -> 0 after the finish line [s] (the race time
    does not depend on it). Default 4.0 (was 2.0): with session 21's policies (docs/RESULTS.md)
    randomized dashes succeed 21 / 25 at 4 m/s and 18 / 25 at 5 m/s (2 s: 17 and
    17 / 25), the 5 m/s stop study 24 / 24 / 24 of 25 (2 s: 11 / 25 / 25; the 4 s failure
    falls decelerating), 4 m/s 25 / 25 / 25 with both."""
    settle_s: float = 5.0
    """Stage 4: stepping in place at 0 m/s after the ramp, before the stop signal [s] (the
    standing policy catches the running gait more often once it has settled: 49 / 50 trials
    at 4 and 5 m/s with 5 s, 41 / 50 with 3 s, session 12's policies; docs/RESULTS.md)."""
    neg_speed: float = -0.1
    """'apex-neg': speed command while waiting for the apex [m/s], in [-1, 0]. Default -0.1
    (was -0.2): with the session 27 pair (62500 + stand 12) the stop study's apex-neg succeeds
    22 / 25 at 4 m/s and 25 / 25 at 5 m/s (-0.2: 19 and 18 / 25; docs/RESULTS.md). The
    running policy never trained on backward commands."""
    neg_min_s: float = 0.5
    """'apex-neg': least time at the negative command before an apex may switch [s]."""
    hold_s: float = 3.0
    """Stage 5: standing after the switch before success is judged [s]."""
    max_race_s: float | None = None
    """A trial not past the finish line this long after the start signal fails [s]; default
    (None): twice the ideal race time at the target speed plus the ramp, at least 30 s. Either
    must lie in `MAX_RACE_RANGE`; a default beyond it (a very slow speed) is refused naming
    the speed and how the default was derived."""
    still_speed: float = 0.05
    """Success: the pelvis's mean horizontal speed over the last `still_window_s` of the hold
    (net displacement / time) below this [m/s]."""
    still_window_s: float = 1.0
    """Success: window of the stillness test [s] (0: the speed at the last step). A window,
    not one sample: under randomization a standing Cassie sways at up to 0.08 m/s with both
    feet planted (3 of 25 randomized 4 m/s trials failed a one-sample test at the end, their
    forward speed within +-0.08 m/s over the last 2 s; docs/RESULTS.md, session 20), while a
    robot stepping or drifting moves its pelvis net."""
    contact_force: float = 20.0
    """Success: each foot's vertical GRF at the end above this [N]."""

    def __post_init__(self) -> None:
        if not (0.0 < self.speed <= 5.0):
            raise ValueError(f"speed={self.speed} m/s: allowed range (0, 5]")
        if self.stop not in STOP_STRATEGIES:
            raise ValueError(f"stop={self.stop!r}: allowed {', '.join(STOP_STRATEGIES)}")
        if self.accel_gait not in ACCEL_GAITS:
            raise ValueError(f"accel_gait={self.accel_gait!r}: allowed {', '.join(ACCEL_GAITS)}")
        checks = {
            "distance": (self.distance, 0.01, 1000.0),
            "start_x": (self.start_x, -10.0, 0.0),
            "stand_s": (self.stand_s, 0.0, 600.0),
            "accel_s": (self.accel_s, 0.0, 600.0),
            "decel_s": (self.decel_s, 0.0, 600.0),
            "settle_s": (self.settle_s, 0.0, 600.0),
            "neg_speed": (self.neg_speed, -1.0, 0.0),
            "neg_min_s": (self.neg_min_s, 0.0, 60.0),
            "hold_s": (self.hold_s, 0.0, 600.0),
            "still_speed": (self.still_speed, 0.0, 10.0),
            "still_window_s": (self.still_window_s, 0.0, 600.0),
            "contact_force": (self.contact_force, 0.0, 1000.0),
        }
        if self.max_race_s is not None:  # only a given one; the default is derived, below
            checks["max_race_s"] = (self.max_race_s, *MAX_RACE_RANGE)
        check_ranges("DashConfig", checks)
        if self.max_race_s is None and not self.race_limit_s <= MAX_RACE_RANGE[1]:
            raise ValueError(
                f"DashConfig.speed={self.speed} m/s: the default race limit "
                f"2*(distance/speed + accel_s) = 2*({self.distance:g}/{self.speed:g} + "
                f"{self.accel_s:g}) = {self.race_limit_s:g} s exceeds {MAX_RACE_RANGE[1]:g} s; "
                "raise the speed (or shorten the distance) or set --max-race-s"
            )

    @property
    def race_limit_s(self) -> float:
        """The time-out of the race [s] (`max_race_s` or its default)."""
        if self.max_race_s is not None:
            return self.max_race_s
        return max(30.0, 2.0 * (self.distance / self.speed + self.accel_s))


def strategy_codes(names: Sequence[str]) -> torch.Tensor:
    """Stop strategy names -> (N,) codes (index into STOP_STRATEGIES)."""
    bad = [s for s in names if s not in STOP_STRATEGIES]
    if bad:
        raise ValueError(f"stop strategy {bad[0]!r}: allowed {', '.join(STOP_STRATEGIES)}")
    return torch.tensor([STOP_STRATEGIES.index(s) for s in names], dtype=torch.long)
