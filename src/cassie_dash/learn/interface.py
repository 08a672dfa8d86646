"""The PD interface of a policy: the model fields that turn its action into torque.

A policy's action is an offset of PD targets from the targets at zero action, under the PD
gains it was trained with; under other gains or another zero the same weights are another
controller. Training checkpoints and policy folders record the task config, model included;
evaluation, the search, the mechanics and the dash build their worlds with the recorded
interface (`policy_model`) and refuse an env that has another, or another policy step
(`check_interface`).

Also what else a policy's records say that a measurement should heed: the file's hash, which
phases and gait schedules record of the policy they were measured on (`measured_on_other`,
`warn_other_policy`), and the randomization ranges its training drew, which a randomized
evaluation, drawing one set for every policy, names where they differ (`say_randomization`).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from cassie_dash.model.mjcf import ModelConfig

PD_INTERFACE = ("kp", "kd", "neutral")
"""The model fields that turn a policy's action into torque (PD gains and the targets at zero
action): a policy runs on the ones it was trained with."""


def _trained_env(policy: Any) -> dict[str, Any]:
    """The task config a policy (``.meta``, or a wrapper's ``.policy.meta``) was trained on,
    as its training config records it; empty if not recorded."""
    meta = getattr(policy, "meta", None)
    if meta is None and hasattr(policy, "policy"):
        return _trained_env(policy.policy)
    return ((meta or {}).get("config") or {}).get("env") or {}


def trained_pd(policy: Any) -> dict[str, tuple[float, ...]]:
    """The PD interface a policy was trained with (empty if not recorded)."""
    model = _trained_env(policy).get("model") or {}
    return {k: tuple(float(x) for x in model[k]) for k in PD_INTERFACE if k in model}


def policy_model(
    policies: Sequence[Any] | Mapping[str, Any], model: ModelConfig | None = None
) -> ModelConfig:
    """`model` (default: 2 kHz) with the PD interface (gains, targets at zero action) the
    `policies` (or role -> policy, for the refusal's wording) were trained with: an action
    means a PD-target offset under those gains, so under others it is another controller.
    Policies trained on different ones cannot share a world (ValueError)."""
    named = (
        dict(policies)
        if isinstance(policies, Mapping)
        else {f"policy {i + 1}": p for i, p in enumerate(policies)}
    )
    pd: dict[str, tuple[float, ...]] = {}
    first: dict[str, str] = {}
    for name, p in named.items():
        for k, v in trained_pd(p).items():
            if pd.setdefault(k, v) != v:
                raise ValueError(
                    f"the {first[k]} and the {name} were trained with different model.{k} "
                    f"({list(pd[k])} and {list(v)}); one world has one set"
                )
            first.setdefault(k, name)
    return replace(model or ModelConfig(), **pd)


def trained_policy_dt(policy: Any) -> float | None:
    """The policy step [s] a policy was trained at (substeps x physics step), if recorded."""
    env = _trained_env(policy)
    step = (env.get("model") or {}).get("timestep")
    return None if "substeps" not in env or step is None else float(env["substeps"]) * step


def check_interface(policy: Any, cfg: Any) -> None:
    """Refuse to run `policy` in an env (`cfg`: its EnvConfig) whose PD interface or policy
    step differs from its training's (a wrapper that repeats each action `hold` env steps,
    as the mechanics' HoldPolicy, acts every `hold` steps)."""
    model = cfg.model
    for k, v in trained_pd(policy).items():
        if tuple(getattr(model, k)) != v:
            raise ValueError(
                f"the policy was trained with model.{k}={list(v)}, the env has "
                f"{list(getattr(model, k))}: build the env with learn.interface.policy_model"
            )
    trained = trained_policy_dt(policy)
    acts = cfg.substeps * model.timestep * getattr(policy, "hold", 1)
    if trained is not None and abs(trained - acts) > 1e-9:
        raise ValueError(
            f"the policy was trained at a policy step of {trained:g} s, this env acts every "
            f"{acts:g} s (substeps x model.timestep)"
        )


def policy_sha256(path: str | Path) -> str | None:
    """sha256 of a policy file (a folder's policy.pt), None if absent: what phases and gait
    schedules record of the policy they were measured on."""
    p = Path(path)
    p = p / "policy.pt" if p.is_dir() else p
    if not p.is_file():
        return None
    return hashlib.sha256(p.read_bytes()).hexdigest()


def weights_sha256(path: str | Path) -> str | None:
    """sha256 of a policy's weights (actor and normalizer, by name), None if it cannot be
    loaded: the same for a training checkpoint and the policy.pt exported from it."""
    from cassie_dash.learn.policy import Policy

    try:
        state = Policy.load(path).net.state_dict()
    except (ValueError, FileNotFoundError, OSError, RuntimeError, KeyError):
        return None
    h = hashlib.sha256()
    for k in sorted(state):
        h.update(k.encode())
        h.update(state[k].detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def policy_record(path: str | Path) -> dict[str, str | None]:
    """What phases and gait schedules record of the policy they were measured on."""
    return {"path": str(path), "sha256": policy_sha256(path), "weights": weights_sha256(path)}


def measured_on_other(recorded: dict | None, policy_path: str | Path, what: str) -> str | None:
    """A warning if `what` (phases, a gait schedule) records the policy it was measured on
    (`policy_record`: its weights' hash, or in older records the file's) and `policy_path` is
    another policy; None if the same or not recorded."""
    if not isinstance(recorded, dict):
        return None
    if recorded.get("weights"):
        if recorded["weights"] == weights_sha256(policy_path):
            return None
    elif not recorded.get("sha256") or recorded["sha256"] == policy_sha256(policy_path):
        return None
    return (
        f"warning: {what} was measured on another policy "
        f"({recorded.get('path', '?')}) than {policy_path}"
    )


def warn_other_policy(schedule: str | None, policy_path: str | Path) -> None:
    """Warn on stderr if the gait schedule `schedule` (a spec of gait.schedule.resolve) was
    searched on another policy than `policy_path` (the optimum of one policy's gaits is
    not another's)."""
    import sys

    from cassie_dash.gait.schedule import fitted_on, schedule_path

    warning = measured_on_other(
        fitted_on(schedule), policy_path, f"schedule {schedule_path(schedule)}"
    )
    if warning:
        print(
            f"{warning}: `cassie-dash search --policy {policy_path}` finds its own", file=sys.stderr
        )


def randomization_differences(policy: Any, drawn: Any) -> list[str]:
    """The randomization fields (`drawn`: the RandomizationConfig an evaluation draws) whose
    ranges differ from those the policy was trained on, as "field: trained T, drawn D"
    (empty if the same or not recorded). Evaluations draw one set for every policy, so that
    their results compare; this names what a policy's own training drew otherwise."""
    from dataclasses import asdict

    trained = _trained_env(policy).get("randomization") or {}
    out = []
    for k, v in asdict(drawn).items():
        if k == "enabled" or k not in trained:
            continue
        t = trained[k]
        same = list(t) == list(v) if isinstance(v, tuple | list) else t == v
        if not same:
            out.append(f"{k}: trained {t}, drawn {list(v) if isinstance(v, tuple) else v}")
    return out


def say_randomization(policy: Any, drawn: Any) -> None:
    """Print the `randomization_differences` of a randomized evaluation, if any."""
    diff = randomization_differences(policy, drawn)
    if diff:
        print("note: the randomized worlds draw the evaluation's ranges; the policy was trained "
              "on others:")  # fmt: skip
        print("\n".join(f"  {d}" for d in diff))
