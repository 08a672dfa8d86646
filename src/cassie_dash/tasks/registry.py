"""Task registry: a name -> (config class, task class). The CLI and tests iterate over it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from cassie_dash.tasks.env import CassieEnv, EnvConfig
from cassie_dash.tasks.run import RunTask, RunTaskConfig
from cassie_dash.tasks.stand import StandTask, StandTaskConfig


@dataclass(frozen=True)
class TaskSpec:
    """A registered task."""

    name: str
    config_cls: type[EnvConfig]
    task_cls: type[CassieEnv]
    description: str


_REGISTRY: dict[str, TaskSpec] = {}


def register(spec: TaskSpec) -> None:
    if spec.name in _REGISTRY:
        raise ValueError(f"task {spec.name!r} is already registered")
    _REGISTRY[spec.name] = spec


def names() -> list[str]:
    return sorted(_REGISTRY)


def get(name: str) -> TaskSpec:
    if name not in _REGISTRY:
        raise ValueError(f"unknown task {name!r}; registered: {names()}")
    return _REGISTRY[name]


def make(name: str, cfg: EnvConfig | None = None, **kwargs: Any) -> CassieEnv:
    """Build task `name` with `cfg` (default config if None)."""
    spec = get(name)
    cfg = cfg or spec.config_cls()
    if not isinstance(cfg, spec.config_cls):
        raise ValueError(f"task {name!r} needs a {spec.config_cls.__name__}, got {type(cfg)}")
    return spec.task_cls(cfg, **kwargs)


register(TaskSpec("run", RunTaskConfig, RunTask, "gait-conditioned running, 0-5 m/s"))
register(TaskSpec("stand", StandTaskConfig, StandTask, "plant the feet and stand still"))
