"""A policy runs on the PD interface (gains, targets at zero action) it was trained with."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from cassie_dash.analysis.rollout import eval_config, rollout
from cassie_dash.dash.trials import make_dash_env
from cassie_dash.learn.config import config_to_dict
from cassie_dash.learn.interface import check_interface, policy_model, trained_pd
from cassie_dash.model import constants as C
from cassie_dash.model.mjcf import ModelConfig
from cassie_dash.tasks.run import RunTask, RunTaskConfig

KP = tuple(float(k) * 1.5 for k in C.KP)
NEUTRAL = tuple(float(q) + (0.1 if i in (2, 7) else 0.0) for i, q in enumerate(C.NEUTRAL))


class StubPolicy:
    """Zero actions; `meta` as a policy folder or checkpoint records it."""

    def __init__(self, model: ModelConfig | None, substeps: int = 50) -> None:
        cfg = RunTaskConfig(model=model, substeps=substeps) if model is not None else None
        env = config_to_dict(cfg) if cfg is not None else None
        self.meta = {"config": {"env": env}} if env is not None else {}

    def reset(self, mask: torch.Tensor | None = None) -> None:
        pass

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.zeros(obs.shape[0], 10)


class Held:
    """A wrapper (as mechanics' HoldPolicy): the interface is the wrapped policy's."""

    def __init__(self, policy: StubPolicy) -> None:
        self.policy = policy


def test_the_interface_comes_from_the_training_config() -> None:
    custom = StubPolicy(ModelConfig(timestep=0.002, kp=KP, neutral=NEUTRAL))
    assert trained_pd(custom)["kp"] == KP and trained_pd(Held(custom))["neutral"] == NEUTRAL
    assert trained_pd(StubPolicy(None)) == {}  # not recorded: today's model
    model = policy_model([custom], ModelConfig(timestep=0.0005))
    assert (model.kp, model.neutral, model.kd) == (KP, NEUTRAL, tuple(C.KD.tolist()))
    assert model.timestep == 0.0005  # the caller's physics, the policy's PD
    assert eval_config(2, policies=[custom]).model.kp == KP
    assert eval_config(2).model.kp == tuple(C.KP.tolist())


def test_policies_trained_on_different_gains_cannot_share_a_world() -> None:
    custom, default = StubPolicy(ModelConfig(kp=KP)), StubPolicy(ModelConfig())
    assert policy_model([default, StubPolicy(None)]).kp == tuple(C.KP.tolist())
    with pytest.raises(ValueError, match="trained with different model.kp"):
        make_dash_env(2, nthread=1, policies=[custom, default])
    with pytest.raises(ValueError, match=r"\['model'\] are the dash's own"):
        make_dash_env(2, nthread=1, model=ModelConfig())
    roles = {"running policy": custom, "standing policy": default}
    with pytest.raises(ValueError, match="the running policy and the standing policy were"):
        make_dash_env(2, nthread=1, policies=roles)


def test_a_policy_on_another_interface_is_refused() -> None:
    custom = StubPolicy(ModelConfig(kp=KP))
    with pytest.raises(ValueError, match=r"trained with model.kp=\[120.0"):
        check_interface(custom, RunTaskConfig())
    env = RunTask(eval_config(2, nthread=1))
    v = torch.zeros(2)
    with pytest.raises(ValueError, match="model.kp"):
        rollout(custom, env, v, v + 0.4, v + 1.25, steps=1)
    check_interface(custom, RunTaskConfig(model=ModelConfig(kp=KP)))  # its own: no complaint


@pytest.mark.parametrize("field", ["kp", "kd", "neutral"])
def test_every_field_of_the_pd_interface_is_checked(field: str) -> None:
    """Damping and the zero-action targets are as much the policy's interface as the gains."""
    value = {"kp": KP, "kd": tuple(float(k) * 2.0 for k in C.KD), "neutral": NEUTRAL}[field]
    custom = StubPolicy(ModelConfig(**{field: value}))
    assert trained_pd(custom)[field] == value
    with pytest.raises(ValueError, match=f"trained with model.{field}="):
        check_interface(custom, RunTaskConfig())
    assert getattr(policy_model([custom]), field) == value


def test_the_task_adds_actions_to_the_models_neutral_targets() -> None:
    """`--task.model.neutral` moves the PD targets at zero action (it was only the keyframe's
    ctrl: the task used the constant and dropped the flag without a word)."""
    cfg = eval_config(2, nthread=1)
    env = RunTask(replace(cfg, model=replace(cfg.model, neutral=NEUTRAL)))
    sent: list[torch.Tensor] = []
    set_targets = env.sim.set_targets
    env.sim.set_targets = lambda t: (sent.append(t.clone()), set_targets(t))[1]
    env.reset()
    env.step(torch.zeros(2, 10))
    assert torch.allclose(sent[-1], torch.tensor(NEUTRAL).expand(2, 10))


def test_a_policy_acts_at_the_step_it_was_trained_at() -> None:
    """Training physics differs (12 x 25/12 ms) but the policy step is the same 25 ms: fine.
    A policy trained at 50 ms is refused at 25 ms, and a wrapper that holds each action for
    two 12.5 ms env steps acts at 25 ms."""
    trained = StubPolicy(ModelConfig(timestep=0.025 / 12), substeps=12)
    check_interface(trained, eval_config(1))
    slow = StubPolicy(ModelConfig(timestep=0.001), substeps=50)
    with pytest.raises(ValueError, match="policy step of 0.05 s, this env acts every 0.025 s"):
        check_interface(slow, eval_config(1))
    held = Held(trained)
    held.hold = 2
    check_interface(held, eval_config(1, substeps=25))
    with pytest.raises(ValueError, match="acts every 0.0125 s"):
        check_interface(Held(trained), eval_config(1, substeps=25))


def test_randomized_evaluations_name_ranges_the_policy_was_not_trained_on(capsys) -> None:
    from cassie_dash.learn.interface import randomization_differences, say_randomization
    from cassie_dash.sim.randomize import RandomizationConfig

    heavy = StubPolicy(ModelConfig())
    env = heavy.meta["config"]["env"]
    env["randomization"] |= {"load": [1.1, 1.25], "load_prob": 0.15}
    drawn = RandomizationConfig()
    diff = randomization_differences(heavy, drawn)
    assert diff == [
        "load: trained [1.1, 1.25], drawn [1.0, 1.0]",
        "load_prob: trained 0.15, drawn 1.0",
    ]
    assert randomization_differences(StubPolicy(ModelConfig()), drawn) == []
    assert randomization_differences(StubPolicy(None), drawn) == []  # not recorded: nothing said
    say_randomization(Held(heavy), drawn)
    assert "the policy was trained on others:\n  load: trained" in capsys.readouterr().out
