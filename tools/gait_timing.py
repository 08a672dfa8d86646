"""Diagnostic: does the policy's contact timing follow the clock it is given?

Usage: python tools/gait_timing.py POLICY SPEEDS [FREQS] (e.g. `policies/run 3,4,5`). Two
worlds per speed, hand-tuned schedule, 2 kHz physics, 2 s command ramp, 5 s analysed after 3 s.
Prints per speed the clock's stride frequency and duty factor (1 - swing ratio) next to the ones
the feet show (touchdowns of > 50 N per second, loaded fraction), the mean foot force inside and
outside the clock's swing windows, and the fraction of steps with both feet unloaded (< 5 N).
With FREQS (e.g. `0.8,1.25,1.875,2.5`): the frequency response instead, the feet's touchdown
rate at each speed for each clock frequency (ratio from the schedule); a gait that follows its
clock steps at the clock's rate, one that ignores it at its own.
"""

import sys

import torch

from cassie_dash.analysis.rollout import eval_config, rollout
from cassie_dash.gait import clock
from cassie_dash.gait.schedule import HandTuned
from cassie_dash.learn.policy import Policy
from cassie_dash.model.mjcf import ModelConfig
from cassie_dash.tasks.run import RunTask


def run(policy_path: str, cmd: torch.Tensor, freq: torch.Tensor | None = None):
    """8 s rollout of (N,) commands on the hand-tuned schedule (freq overridden if given)."""
    torch.set_num_threads(1)
    env = RunTask(eval_config(len(cmd), nthread=1, model=ModelConfig()))
    ratio, f0 = HandTuned()(cmd)
    freq = f0 if freq is None else freq
    tr = rollout(Policy.load(policy_path), env, cmd, ratio, freq, 320, ramp_s=2.0)
    return env, tr, ratio, freq


def main(policy_path: str, speeds: list[float]) -> None:
    env, tr, ratio, freq = run(policy_path, torch.tensor(speeds).repeat_interleave(2))
    phases = clock.foot_phases(tr.phase[120:])
    swing = clock.swing_indicator(phases, ratio[None, :, None], env.cfg.kappa)
    force = tr.foot_force[120:].norm(dim=-1)  # (T, N, 2)
    loaded = force > 50.0
    rate = touchdown_rate(force, tr.dt)  # (N,)
    print("speed  clock f / duty   feet f / duty   F swing / stance [N]   aerial   mean v")
    for i, v in enumerate(speeds):
        c = slice(2 * i, 2 * i + 2)
        s, f = swing[:, c], force[:, c]
        f_swing = float((s * f).sum() / s.sum())
        f_stance = float(((1 - s) * f).sum() / (1 - s).sum())
        aerial = float((f.max(-1).values < 5.0).float().mean())
        print(
            f"{v:5g}  {freq[2 * i]:.2f} Hz / {1 - ratio[2 * i]:.2f}   "
            f"{rate[c].mean():.2f} Hz / {loaded[:, c].float().mean():.2f}   "
            f"{f_swing:7.0f} / {f_stance:4.0f}            {aerial:.3f}    "
            f"{tr.base_vel[120:, c, 0].mean():.2f}"
        )
    print("fell:", tr.fell.tolist())


def touchdown_rate(force: torch.Tensor, dt: float) -> torch.Tensor:
    """(T, N, 2) foot force norms -> (N,) touchdowns (> 50 N) per foot per second."""
    loaded = force > 50.0
    return (loaded[1:] & ~loaded[:-1]).float().sum(0).mean(-1) / (force.shape[0] * dt)


def freq_response(policy_path: str, speeds: list[float], freqs: list[float]) -> None:
    grid = [(v, f) for v in speeds for f in freqs]
    cmd = torch.tensor([v for v, _ in grid]).repeat_interleave(2)
    freq = torch.tensor([f for _, f in grid]).repeat_interleave(2)
    _, tr, _, _ = run(policy_path, cmd, freq)
    rate = touchdown_rate(tr.foot_force[120:].norm(dim=-1), tr.dt)
    print("speed  clock [Hz] -> feet [Hz]")
    for i, (v, f) in enumerate(grid):
        print(f"{v:5g}  {f:5.3g} -> {rate[2 * i : 2 * i + 2].mean():.2f}")


if __name__ == "__main__":
    speeds = [float(s) for s in sys.argv[2].split(",")]
    if len(sys.argv) > 3:
        freq_response(sys.argv[1], speeds, [float(f) for f in sys.argv[3].split(",")])
    else:
        main(sys.argv[1], speeds)
