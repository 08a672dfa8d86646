"""Diagnostic: how often each motor runs at its torque limit, static and speed-dependent.

Usage: python tools/saturation.py POLICY SPEEDS (e.g. `policies/run 1,3,4,5`). Two worlds per
speed, hand-tuned schedule, 2 kHz physics, 2 s command ramp, 5 s analysed after 3 s. Prints
per motor the fraction of samples at >= 98 % of the static limit and of the drive's
speed-dependent limit (`analysis.events.torque_available`), the peak |speed| / no-load
speed, and the fraction of samples whose action (PD-target offset) is at the policy's bound.
"""

import sys

import numpy as np
import torch

from cassie_dash.analysis.events import saturation
from cassie_dash.analysis.rollout import eval_config, rollout
from cassie_dash.gait.schedule import HandTuned
from cassie_dash.learn.policy import Policy
from cassie_dash.model.constants import MOTOR_NAMES, NOLOAD_SPEED_JOINT
from cassie_dash.model.mjcf import ModelConfig
from cassie_dash.tasks.run import RunTask


def main(policy_path: str, speeds: list[float]) -> None:
    torch.set_num_threads(1)
    policy = Policy.load(policy_path)
    cmd = torch.tensor(speeds).repeat_interleave(2)
    env = RunTask(eval_config(len(cmd), nthread=1, substeps=50, model=ModelConfig()))
    ratio, freq = HandTuned()(cmd)
    tr = rollout(policy, env, cmd, ratio, freq, 320, ramp_s=2.0)
    tau, w = tr.torque[120:].numpy(), tr.motor_vel[120:].numpy()
    alive = tr.alive[120:].numpy()
    static = saturation(tau, alive, 0.98)
    limited = saturation(tau, alive, 0.98, w)
    peak = np.abs(w).max(0) / NOLOAD_SPEED_JOINT
    clip = policy.net.arch["action_clip"] or float("inf")
    bound = (np.abs(tr.action[120:].numpy()) >= 0.99 * clip).mean(0)  # (N, 10)
    print(f"action bound {clip:g} rad")
    print("motor".ljust(16), *(f"{v:>5g} m/s static / speed / peak w / bound" for v in speeds))
    cols = [slice(2 * i, 2 * i + 2) for i in range(len(speeds))]  # the two worlds per speed
    for j, name in enumerate(MOTOR_NAMES):
        cells = [
            f"{static[c, j].mean():>10.3f} {limited[c, j].mean():.3f} {peak[c, j].max():.2f}"
            f" {bound[c, j].mean():.2f}"
            for c in cols
        ]
        print(name.ljust(16), *(c.ljust(38) for c in cells))
    print("fell:", tr.fell.tolist())


if __name__ == "__main__":
    main(sys.argv[1], [float(s) for s in sys.argv[2].split(",")])
