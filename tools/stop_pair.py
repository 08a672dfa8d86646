"""Diagnostic: a candidate standing policy's catch in randomized dashes, paired with the ship.

Usage: python tools/stop_pair.py N SPEED SEED CANDIDATE. Runs N randomized dashes (`cassie-dash
dash --dr`, seed SEED) with the shipped running and standing policies up to the stop switch;
after it CANDIDATE (a standing policy folder or checkpoint) stands. Every trial reaches the
switch in the state the shipped pair hands it (the standing policy also holds Cassie before
the start signal, and another one there would change every trajectory), so the candidate and
the ship differ only in the catch. CANDIDATE policies/stand gives the ship's own numbers.
Prints successes, falls after the switch and every failure's reason and stage.
"""

import sys

import torch

from cassie_dash.dash.config import EVENTS, STAGES, DashConfig
from cassie_dash.dash.trials import load_policies, phases_for, run_trials
from cassie_dash.tasks.env import POLICY_DT


class Handover:
    """`before` for the first `calls` calls (the stand before the start), `after` from then on;
    both step on every call so each keeps its LSTM state current."""

    def __init__(self, before, after, calls: int):
        self.before, self.after, self.calls, self.k = before, after, calls, 0
        self.meta = after.meta  # the candidate's training record: the dash checks its PD

    def reset(self, mask=None) -> None:
        self.before.reset(mask)
        self.after.reset(mask)

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        self.k += 1
        a, b = self.before.act(obs), self.after.act(obs)
        return a if self.k <= self.calls else b


def main(n: int, speed: float, seed: int, candidate: str) -> None:
    run_p, ship = load_policies("policies/run", "policies/stand")
    _, cand = load_policies("policies/run", candidate)
    cfg = DashConfig(speed=speed)
    stand = Handover(ship, cand, round(cfg.stand_s / POLICY_DT))
    out, _ = run_trials(run_p, stand, phases_for("policies/run"), cfg, trials=n, dr=True, seed=seed)
    switched = torch.isfinite(out.times[:, EVENTS.index("switch")])
    after = (out.fell_stage == STAGES.index("stop")) & switched
    reasons = sorted(
        f"{r['fail_reason']}:{r['fell_stage']}" for r in out.rows() if not r["success"]
    )
    print(f"{candidate} {speed} m/s seed {seed}: success {int(out.success.sum())} / {n}, "
          f"fell after the switch {int(after.sum())}; failures {reasons}")  # fmt: skip


if __name__ == "__main__":
    a = sys.argv[1:]
    main(int(a[0]), float(a[1]), int(a[2]), a[3])
