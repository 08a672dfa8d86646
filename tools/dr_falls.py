"""Diagnostic: which randomized parameters go with falls at one speed command.

Usage: python tools/dr_falls.py POLICY N_WORLDS SPEED [SEED [RAMP_S [SECONDS]]] (defaults 5,
2 s ramp from rest, 13 s). Prints the fall fraction, the fall times, the termination terms that
ended the falls, and every randomized parameter whose correlation with falling exceeds 0.3 in
magnitude.
"""

import sys

import torch

from cassie_dash.analysis.rollout import eval_config, rollout
from cassie_dash.gait.schedule import HandTuned
from cassie_dash.learn.policy import Policy
from cassie_dash.model.mjcf import ModelConfig
from cassie_dash.tasks.run import RunTask


def main(
    policy_path: str, n: int, speed: float, seed: int = 5, ramp_s: float = 2.0, seconds: float = 13
) -> None:
    policy = Policy.load(policy_path)
    cfg = eval_config(n, dr=True, seed=seed, nthread=1, substeps=50, model=ModelConfig())
    env = RunTask(cfg)
    causes: dict[int, list[str]] = {}  # world -> the terms that fired first
    terms_fn = env.termination_terms

    def recording(st):
        terms = terms_fn(st)
        for name, hit in terms.items():
            for i in hit.nonzero().flatten().tolist():
                if i not in causes or causes[i][0] == env.episode_length_buf[i].item():
                    causes.setdefault(i, [env.episode_length_buf[i].item()]).append(name)
        return terms

    env.termination_terms = recording
    cmd = torch.full((n,), speed)
    ratio, freq = HandTuned()(cmd)
    tr = rollout(policy, env, cmd, ratio, freq, round(seconds / env.policy_dt), ramp_s=ramp_s)
    fell = tr.fell.float()
    t_fall = tr.alive.float().sum(0) * env.policy_dt
    print(f"fell {fell.mean().item():.2f}")
    print(
        "fall times [s]",
        sorted(round(t, 1) for t, f in zip(t_fall.tolist(), fell.tolist(), strict=True) if f),
    )
    print("causes", sorted({name for c in causes.values() for name in c[1:]}))
    # no auto-reset in a rollout: env.params still hold the parameters each world ran with
    for name, value in env.params.items():
        x = value.reshape(n, -1).float()
        for j in range(x.shape[1]):
            c = torch.corrcoef(torch.stack([x[:, j], fell]))[0, 1].item()
            if abs(c) > 0.3:
                print(
                    f"{name}[{j}] corr {c:+.2f}  fell mean {x[fell > 0, j].mean():.3f}"
                    f"  ok mean {x[fell == 0, j].mean():.3f}"
                )


if __name__ == "__main__":
    a = sys.argv[1:]
    extra = [f(x) for f, x in zip((int, float, float), a[3:], strict=False)]
    main(a[0], int(a[1]), float(a[2]), *extra)
