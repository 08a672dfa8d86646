"""What `cassie-dash train run|stand` refuses before it builds anything: the run folder, the
policy step, the device, the mini-batches (`preflight`), and a flag the run would drop without
a word (`refused`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from cassie_dash.commands.common import flag_given

if TYPE_CHECKING:
    from cassie_dash.commands.train import TrainRunArgs, TrainStandArgs


def _rel(path: Path) -> str:
    """``path`` relative to the working folder where it lies below it (for messages)."""
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def policy_step(substeps: int, timestep: float) -> str | None:
    """A policy trained at another step than 25 ms could not be evaluated, searched, shipped
    or dashed (they all act every `POLICY_DT`): refused before the hours of training."""
    from cassie_dash.tasks.env import POLICY_DT

    dt = substeps * timestep
    if abs(dt - POLICY_DT) <= 1e-9:
        return None
    n = POLICY_DT / timestep
    fix = f"--task.substeps {round(n)}" if abs(n - round(n)) < 1e-6 else "a timestep dividing 25 ms"
    return (
        f"--task.substeps {substeps} x --task.model.timestep {timestep:g} s is a policy step of "
        f"{dt:g} s; evaluation, search and the dash act every {POLICY_DT:g} s (40 Hz): give {fix}"
    )


def preflight(args: TrainRunArgs | TrainStandArgs) -> str | None:
    """What stops this run before anything is built (None: nothing): the run folder, the
    device, the PPO mini-batches against the worlds."""
    import torch

    from cassie_dash.io import check_out
    from cassie_dash.learn.checkpoint import LATEST

    try:
        check_out(args.out, "dir")  # a file, or a folder below a file
    except ValueError as e:
        return str(e)
    out = Path(args.out)
    held = (out / LATEST).exists() or (out / "metrics.csv").exists()
    if held and args.resume is None and not args.overwrite:
        resume = f"--resume {out / LATEST} goes on with it, " if (out / LATEST).exists() else ""
        return (
            f"--out {args.out} already holds a run: {resume}--overwrite starts it again (its "
            "curve is dropped), or give another --out"
        )
    home = Path(args.resume).absolute().parent.resolve() if args.resume else None
    if held and home is not None and out.resolve() != home and not args.overwrite:
        # the resume would cut that run's curve to the checkpoint's iteration and replace its
        # latest.pt with this one's
        own = (home / LATEST).exists() or (home / "metrics.csv").exists()  # a run folder
        hint = f"--out {_rel(home)} goes on in the checkpoint's own run folder, " if own else ""
        return (
            f"--out {args.out} holds another run than {args.resume}'s: {hint}a new --out "
            "starts a folder for the resume, --overwrite resumes into it anyway (its curve past "
            "the checkpoint and its latest.pt are replaced)"
        )
    refused = policy_step(args.task.substeps, args.task.model.timestep)
    if refused:
        return refused
    try:
        dev = torch.device(args.device)
    except RuntimeError:
        return f"--device {args.device!r}: not a torch device (cpu, cuda, cuda:0, ...)"
    if dev.type == "cuda" and not torch.cuda.is_available():
        return f"--device {args.device}: no CUDA device on this machine (use --device cpu)"
    try:
        args.ppo.validate(args.envs)
    except ValueError as e:
        return f"{e} (--envs {args.envs}, --ppo.num-mini-batches {args.ppo.num_mini_batches})"
    return None


# (config, field, the flag that sets it): --envs / --threads / --seed carry these
_SHADOWED = [("task", "num_envs", "envs"), ("task", "nthread", "threads")]
_SHADOWED += [("task", "seed", "seed"), ("ppo", "seed", "seed")]


def refused(args: TrainRunArgs | TrainStandArgs, argv: list[str]) -> str | None:
    """A flag given that the run would drop without a word (None: none): a --task.num-envs
    (etc.) that --envs / --threads / --seed override (by whether it is in ``argv``: one equal
    to the config's default slipped through a comparison with it), random episode starts on a
    resume (they act at a fresh start only), a pose library given that is not an .npz file."""
    for group, key, by in _SHADOWED:
        flag = f"--{group}.{key.replace('_', '-')}"
        given, value = getattr(getattr(args, group), key), getattr(args, by)
        if flag_given(argv, flag) and given != value:
            return f"{flag} {given}: set by --{by} (now {value}); give --{by} {given} instead"
    starts = ("--random-episode-starts", "--no-random-episode-starts")
    if args.resume is not None and (args.random_episode_starts or flag_given(argv, *starts)):
        return "--random-episode-starts acts at a fresh start only: drop it with --resume"
    lib = getattr(args.task, "pose_library", None)
    if lib and flag_given(argv, "--task.pose-library"):
        p = Path(lib)
        why = "no such file" if not p.exists() else "a folder" if p.is_dir() else None
        if why or p.suffix != ".npz":
            return (
                f"--task.pose-library {lib}: {why or 'not an .npz file'}; give the .npz "
                "`cassie-dash poses` records, or --task.pose-library None (nominal starts)"
            )
    return None
