"""Dynamics randomization: ranges (config), sampling (seeded) and the parameter vocabulary.

A sample is a dict of named per-world multipliers/offsets. Backends apply them to their own
model fields; `PARAM_NAMES` is the full vocabulary, and an unknown name is an error (a knob
that silently does nothing is worse than none). Ranges follow roadrunner (PRIOR_ART §4).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import torch

PARAM_NAMES = (
    "friction_scale",  # (n,) floor/foot sliding friction multiplier
    "mass_scale",  # (n, nbody) body mass multiplier (inertia scales with it)
    "com_offset",  # (n, nbody, 3) CoM offset in the body frame [m]
    "damping_scale",  # (n, nv) joint damping multiplier
    "spring_scale",  # (n, 4) shin/heel spring stiffness multiplier (L shin, L heel, R shin, R heel)
    "kp_scale",  # (n, 10) PD stiffness multiplier
    "kd_scale",  # (n, 10) PD damping multiplier
    "torque_efficiency",  # (n, 10) motor output multiplier (gain and bias scale together)
    "contact_stiffness_scale",  # (n,) contact time-constant multiplier (solref[0]) of all geoms
    "delay_s",  # (n,) PD-target delay of every motor [s] (needs ModelConfig.delay_steps)
)


@dataclass(frozen=True)
class RandomizationConfig:
    """Per-world dynamics randomization at reset. A range (lo, hi) is sampled uniformly."""

    enabled: bool = True
    """Master switch; `False` gives every world the nominal model (evaluation)."""
    friction: tuple[float, float] = (0.8, 1.2)
    """Friction multiplier range [-]."""
    mass: tuple[float, float] = (0.75, 1.25)
    """Body mass multiplier range [-], independently per body."""
    load: tuple[float, float] = (1.0, 1.0)
    """Whole-robot mass multiplier range [-], one draw per world on top of `mass` (a heavier or
    lighter Cassie: per-body draws average out, so a Cassie 15 % heavier overall is rare under
    `mass` alone). (1, 1) draws nothing, leaving the other draws' random stream unchanged."""
    load_prob: float = 1.0
    """Probability that a world gets the `load` draw; the others keep load 1 [-]. Below 1 a
    mixture: most worlds nominal, some heavy, so the policy gains by telling them apart rather
    than hedging for the mean."""
    com: float = 0.01
    """Half-width of the uniform CoM offset per axis [m]."""
    damping: tuple[float, float] = (0.5, 3.5)
    """Joint damping multiplier range [-] (roadrunner's 1 + U[-0.5, 2.5])."""
    spring: tuple[float, float] = (0.8, 1.2)
    """Shin/heel spring stiffness multiplier range [-]."""
    kp: tuple[float, float] = (0.9, 1.1)
    """PD stiffness multiplier range [-]."""
    kd: tuple[float, float] = (0.9, 1.1)
    """PD damping multiplier range [-]."""
    efficiency: tuple[float, float] = (0.9, 1.0)
    """Torque efficiency range [-]."""
    contact_stiffness: tuple[float, float] = (0.9, 1.1)
    """Contact solref time-constant multiplier range [-]."""
    delay: tuple[float, float] = (0.0, 0.0)
    """PD-target delay range [s]; must fit the model's delay buffer (ModelConfig.delay_steps).
    (0, 0) keeps the model's own delay."""
    encoder_offset: float = 0.05
    """Half-width of the per-episode motor encoder offset [rad] (applied by the task)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                lo, hi = v
                if not (0.0 <= lo <= hi):
                    raise ValueError(
                        f"RandomizationConfig.{f.name}={v}: need 0 <= lo <= hi (multipliers)"
                    )
                if f.name == "delay" and hi > 0.02:
                    raise ValueError(f"RandomizationConfig.delay={v}: allowed within [0, 0.02] s")
                if f.name == "efficiency" and hi > 1.0:
                    raise ValueError(f"RandomizationConfig.efficiency={v}: allowed within [0, 1]")
            elif f.name == "load_prob" and not (0.0 <= v <= 1.0):
                raise ValueError(f"RandomizationConfig.load_prob={v}: allowed range [0, 1]")
            elif f.name in ("com", "encoder_offset") and not (0.0 <= v <= 0.1):
                raise ValueError(f"RandomizationConfig.{f.name}={v}: allowed range [0, 0.1]")


def _u(lo: float, hi: float, shape: tuple[int, ...], g: torch.Generator) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(shape, generator=g)


def sample_params(
    cfg: RandomizationConfig, n: int, nbody: int, nv: int, g: torch.Generator
) -> dict[str, torch.Tensor]:
    """Draw one parameter set per world. Disabled -> the nominal values (all ones/zeros)."""
    if not cfg.enabled:
        return nominal_params(n, nbody, nv)
    params = {
        "friction_scale": _u(*cfg.friction, (n,), g),
        "mass_scale": _u(*cfg.mass, (n, nbody), g),
        "com_offset": _u(-cfg.com, cfg.com, (n, nbody, 3), g),
        "damping_scale": _u(*cfg.damping, (n, nv), g),
        "spring_scale": _u(*cfg.spring, (n, 4), g),
        "kp_scale": _u(*cfg.kp, (n, 10), g),
        "kd_scale": _u(*cfg.kd, (n, 10), g),
        "torque_efficiency": _u(*cfg.efficiency, (n, 10), g),
        "contact_stiffness_scale": _u(*cfg.contact_stiffness, (n,), g),
        # a nominal delay is written, not drawn: the draws after it match a config without it
        "delay_s": _u(*cfg.delay, (n,), g) if cfg.delay != (0.0, 0.0) else torch.zeros(n),
    }
    if cfg.load != (1.0, 1.0):  # drawn last: the draws above match a config without it
        load = _u(*cfg.load, (n, 1), g)
        if cfg.load_prob < 1.0:  # the mixture's pick, drawn after the factor
            load = torch.where(torch.rand((n, 1), generator=g) < cfg.load_prob, load, 1.0)
        params["mass_scale"] = params["mass_scale"] * load
    return params


def nominal_params(n: int, nbody: int, nv: int) -> dict[str, torch.Tensor]:
    """The identity parameter set (the model as built; no delay, which a world reset to it
    after a randomized delay must not keep)."""
    return {
        "friction_scale": torch.ones(n),
        "mass_scale": torch.ones(n, nbody),
        "com_offset": torch.zeros(n, nbody, 3),
        "damping_scale": torch.ones(n, nv),
        "spring_scale": torch.ones(n, 4),
        "kp_scale": torch.ones(n, 10),
        "kd_scale": torch.ones(n, 10),
        "torque_efficiency": torch.ones(n, 10),
        "contact_stiffness_scale": torch.ones(n),
        "delay_s": torch.zeros(n),
    }


def check_delay(delay_s: torch.Tensor | np.ndarray, cap: float) -> None:
    """Refuse PD-target delays outside [0, cap] s (the model's delay buffer holds `cap`)."""
    d = torch.as_tensor(delay_s).detach().cpu().double()
    bad = d[(d < 0) | (d > cap + 1e-7)]
    if bad.numel():
        raise ValueError(
            f"delay_s={float(bad[0]):.4g} s: allowed range [0, {cap:.4g}] s for this model "
            "(raise ModelConfig.delay_steps to allow longer delays)"
        )


def check_names(params: dict[str, torch.Tensor]) -> None:
    """Refuse parameter names outside the vocabulary."""
    unknown = sorted(set(params) - set(PARAM_NAMES))
    if unknown:
        raise ValueError(f"unknown randomization parameter(s) {unknown}; allowed: {PARAM_NAMES}")
