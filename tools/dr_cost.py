"""Study: which part of the dash's randomization (`--dr`) costs it speed or trials.

Usage: python tools/dr_cost.py [TRIALS [SPEED [RUN_POLICY]]] (defaults 20, 5 m/s,
policies/run). Runs TRIALS dashes (default controller, seed 0) per case: sensor noise only, the
dynamics only, and the dynamics with one knob held at nominal (torque efficiency, joint damping,
per-body mass). Prints one JSON line per case: successes, trials that reached the line, their
mean race time, cruising speed and the start's cost.
"""

import json
import sys

from cassie_dash.dash.controller import DashConfig, DashController
from cassie_dash.dash.trials import load_policies, make_dash_env, phases_for, summarize
from cassie_dash.sim.randomize import RandomizationConfig as R
from cassie_dash.tasks.env import NoiseConfig

CASES = {  # name -> (randomization, sensor noise)
    "noise only": (R(enabled=False), True),
    "dynamics only": (R(), False),
    "dynamics, efficiency 1": (R(efficiency=(1.0, 1.0)), False),
    "dynamics, damping 1": (R(damping=(1.0, 1.0)), False),
    "dynamics, mass 1": (R(mass=(1.0, 1.0)), False),
}
KEYS = ("n_success", "n_finished", "finish_time_s", "cruise_speed", "start_loss_s")


def main(trials: int = 20, speed: float = 5.0, run_path: str = "policies/run") -> None:
    run, stand = load_policies(run_path, "policies/stand")
    phases = phases_for(run_path)
    for name, (rand, noise) in CASES.items():
        env = make_dash_env(trials, randomization=rand, noise=NoiseConfig(enabled=noise))
        out = DashController(env, run, stand, phases, DashConfig(speed=speed)).run()
        s = summarize(out)
        print(json.dumps({"case": name, "speed": speed} | {k: s[k] for k in KEYS}), flush=True)


if __name__ == "__main__":
    a = sys.argv[1:]
    main(int(a[0]) if a else 20, float(a[1]) if len(a) > 1 else 5.0, *a[2:3])
