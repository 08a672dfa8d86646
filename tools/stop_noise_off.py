"""Study: the paired stop study on randomized robots with the sensor noise off (dynamics only).

Usage: python tools/stop_noise_off.py [TRIALS [SPEED [OUT]]] (defaults 50, 5 m/s,
runs/stop_noise_off). With `--dr` the dash's stop study pairs robots and starts, but the sensor
noise is drawn per world and step; here it is off, so trial i of every strategy is the same
deterministic robot until the stop. Prints the study's rows and the paired comparison as JSON
lines; writes trials.csv and robots.csv into OUT.
"""

import json
import sys
from pathlib import Path

from cassie_dash.dash import studies as S
from cassie_dash.dash import trials as T
from cassie_dash.dash.config import DashConfig
from cassie_dash.tasks.env import NoiseConfig


def main(trials: int = 50, speed: float = 5.0, out: str = "runs/stop_noise_off") -> None:
    run, stand = T.load_policies("policies/run", "policies/stand")
    phases = T.phases_for("policies/run")
    cfg = DashConfig(speed=speed)
    rows, outcome, env = S.stop_study(
        run, stand, phases, cfg, trials=trials, dr=True,
        env_overrides={"noise": NoiseConfig(enabled=False)},
    )  # fmt: skip
    T.write_trials_csv(outcome, Path(out) / "trials.csv")
    T.write_robots_csv(env, outcome, Path(out) / "robots.csv", robots=trials)
    for r in [*rows, *S.stop_pairs(outcome, trials)]:
        print(json.dumps(r), flush=True)


if __name__ == "__main__":
    a = sys.argv[1:]
    main(int(a[0]) if a else 50, float(a[1]) if len(a) > 1 else 5.0, *a[2:3])
