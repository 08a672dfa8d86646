"""Study: does the gait during the start limit the dash's acceleration?

Usage: python tools/start_gait.py [SPEED [SECONDS [RUN_POLICY]]] (defaults 5 m/s, 2 s,
policies/run). Runs one batched dash start per (ratio, freq) of a grid within the training box
around the schedule at SPEED (ratio -0.2 to +0.1, freq -0.3 to +0.15 Hz), every world from the
same start pose, with those gait inputs for the first SECONDS after the signal and the dash's
own afterwards (world 0: the dash's gait throughout). Prints pelvis x at 3, 5 and 8 s after the
signal, best first: a start gait that accelerated harder would lead at 3-5 s.
"""

import itertools
import sys
from dataclasses import replace

import torch

from cassie_dash.dash.config import DashConfig
from cassie_dash.dash.controller import DashController, place_at_start
from cassie_dash.dash.trials import load_policies, make_dash_env, phases_for
from cassie_dash.gait.schedule import resolve

MARKS = (3.0, 5.0, 8.0)


def main(speed: float = 5.0, seconds: float = 2.0, run_path: str = "policies/run") -> None:
    run, stand = load_policies(run_path, "policies/stand")
    cfg = replace(DashConfig(), speed=speed)
    r_dash, f_dash = resolve(cfg.schedule)(torch.tensor([speed]))
    r0, f0 = float(r_dash[0]), float(f_dash[0])
    grid = [(None, None)] + [
        (round(r, 3), round(f, 3))
        for r, f in itertools.product(
            [r0 - 0.2, r0 - 0.1, r0, min(r0 + 0.1, 0.95)], [f0 - 0.3, f0 - 0.15, f0, f0 + 0.15]
        )
    ]
    n = len(grid)
    env = make_dash_env(n)
    same = torch.zeros(n, dtype=torch.long)
    ctrl = DashController(
        env, run, stand, phases_for(run_path), cfg,
        place_start=lambda e, x0: place_at_start(e, x0, same),
    )  # fmt: skip
    ratio = torch.tensor([float("nan") if r is None else r for r, _ in grid])
    freq = torch.tensor([float("nan") if f is None else f for _, f in grid])
    dash_gait = ctrl.schedule

    def start_gait(v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        r, f = dash_gait(v)
        t = ctrl.k * ctrl.dt - ctrl._ev("accelerate")
        on = (t >= -1e-6) & (t < seconds) & ~ratio.isnan()
        return torch.where(on, ratio, r), torch.where(on, freq, f)

    ctrl.schedule = start_gait
    ctrl.start()
    x_at: dict[float, torch.Tensor] = {}
    while len(x_at) < len(MARKS):
        ctrl.step()
        t = ctrl.k * ctrl.dt - cfg.stand_s
        for m in MARKS:
            if m not in x_at and t >= m - 1e-6:
                x_at[m] = env._state.base_pos[:, 0].clone()
    print(f"speed {speed} m/s, start gait for {seconds} s; pelvis x [m] after the signal")
    for i in sorted(range(n), key=lambda i: -float(x_at[MARKS[-1]][i])):
        name = "dash's gait" if grid[i][0] is None else f"ratio {grid[i][0]} freq {grid[i][1]}"
        xs = " ".join(f"{m:g}s {float(x_at[m][i]):6.2f}" for m in MARKS)
        print(f"{name:24s} {xs}  fell {bool(ctrl.failed[i])}")


if __name__ == "__main__":
    a = sys.argv[1:]
    main(float(a[0]) if a else 5.0, float(a[1]) if len(a) > 1 else 2.0, *a[2:3])
