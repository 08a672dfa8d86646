"""Diagnostic: the standing policy from the dash's start pose under randomization.

Usage: python tools/stand_start.py N_WORLDS SEED [STAND_POLICY]. Places N randomized worlds at
the dash's start (as `cassie-dash dash --dr` does), runs the standing policy for 4 s, prints how
many fell and the randomized parameters on which the fallen draws sit furthest from the mean.
"""

import sys

import torch

from cassie_dash.dash.controller import place_at_start
from cassie_dash.dash.trials import load_policies, make_dash_env


def main(n: int, seed: int, stand_path: str = "policies/stand") -> None:
    _, stand = load_policies("policies/run", stand_path)
    env = make_dash_env(n, dr=True, seed=seed)
    place_at_start(env, -0.2)
    stand.reset()
    fell = torch.zeros(n, dtype=torch.bool)
    for _ in range(round(4.0 / env.policy_dt)):
        env.set_commands(torch.zeros(n), torch.full((n,), 0.4), torch.full((n,), 1.25))
        obs = env.get_observations()["policy"]
        with torch.no_grad():
            action = stand.act(obs[:, :35])
        fell |= env.step(action)[3]["terminated"].bool()
    print(f"seed {seed}: fell {int(fell.sum())} / {n}, worlds {fell.nonzero().flatten().tolist()}")
    if not fell.any():
        return
    rows = []
    for name, value in env.params.items():  # no auto-reset: the parameters each world ran with
        x = value.reshape(n, -1).float()
        for j in range(x.shape[1]):
            sd = x[:, j].std()
            if sd > 1e-9:
                z = ((x[fell, j] - x[:, j].mean()) / sd).mean().item()
                rows.append((z, f"{name}[{j}]", [round(v, 3) for v in x[fell, j].tolist()]))
    for z, name, vals in sorted(rows, key=lambda r: -abs(r[0]))[:8]:
        print(f"{name} mean z {z:+.2f}, fallen {vals}")


if __name__ == "__main__":
    a = sys.argv[1:]
    main(int(a[0]), int(a[1]), *a[2:3])
