"""Train the running task on MuJoCo Warp for a wall-clock budget; checkpoint like Ctrl-C.

    python3 tools/gpu_train.py --envs 4096 --seconds 420 --resume policies/run/checkpoint.pt \
        --out /tmp/run
Prints one JSON summary line (iteration, samples, samples_per_s, checkpoint, ...).
"""

import argparse
import json
import threading
from dataclasses import replace

from cassie_dash.commands.train import campaign_ppo, training_model
from cassie_dash.learn.config import TrainConfig
from cassie_dash.learn.runner import Runner
from cassie_dash.sim.warp import WarpSim
from cassie_dash.tasks import registry
from cassie_dash.tasks.run import RunTaskConfig

ap = argparse.ArgumentParser()
ap.add_argument("--envs", type=int, default=4096)  # must divide by PPO num_mini_batches (4)
ap.add_argument("--seconds", type=float, default=420.0)
ap.add_argument("--resume", default=None)
ap.add_argument("--out", default="/tmp/run")
ap.add_argument("--device", default="cuda:0")
ap.add_argument("--seed", type=int, default=0)
args = ap.parse_args()

task = RunTaskConfig(substeps=25, model=training_model(), num_envs=args.envs, seed=args.seed)
env = registry.make("run", task, sim=WarpSim(args.envs, 1, task.model, device=args.device))
train = TrainConfig(
    task="run",
    num_envs=args.envs,
    samples=10**12,  # the clock stops the run, not the sample budget
    out_dir=args.out,
    resume=args.resume,
    overwrite=args.resume is None,
    device=args.device,
    progress=False,
)
runner = Runner(env, replace(campaign_ppo(), seed=args.seed), train, obs_layout=env.obs_layout())
timer = threading.Timer(args.seconds, runner.request_stop)  # saves at the next env step
timer.daemon = True
timer.start()
out = runner.learn()
timer.cancel()
print(json.dumps(out | {"envs": args.envs, "device": args.device}), flush=True)
