"""Batched simulator: resets, divergence isolation, determinism, randomization knobs."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from cassie_dash.model.constants import NEUTRAL, NOMINAL_QPOS
from cassie_dash.sim.cpu import CpuSim
from cassie_dash.sim.randomize import RandomizationConfig, nominal_params, sample_params

N = 4


def _start(sim: CpuSim) -> None:
    n = sim.num_worlds
    sim.reset(
        torch.arange(n),
        torch.tensor(NOMINAL_QPOS).expand(n, -1),
        torch.zeros(n, sim.model.nv),
        torch.tensor(NEUTRAL).expand(n, -1),
    )


@pytest.fixture(scope="module")
def sim() -> CpuSim:
    return CpuSim(N, 2)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="num_worlds=0"):
        CpuSim(0)
    with pytest.raises(ValueError, match="nthread=0"):
        CpuSim(1, 0)
    with pytest.raises(ValueError, match="substeps=0"):
        CpuSim(1, 1).step(0)


def test_step_matches_plain_mj_step_loop(sim: CpuSim) -> None:
    """Oracle: the batch equals a plain per-world mj_step loop, bit for bit."""
    _start(sim)
    targets = torch.tensor(NEUTRAL).expand(N, -1) + 0.1 * torch.randn(N, 10)
    sim.set_targets(targets)
    st = sim.step(50)
    m = sim.model
    for w in range(N):
        d = mujoco.MjData(m)
        d.qpos[:] = NOMINAL_QPOS
        d.ctrl[:] = targets[w].double().numpy()
        mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d, nstep=50)
        np.testing.assert_array_equal(sim._qpos[w], d.qpos)
        assert torch.allclose(st.qpos[w], torch.tensor(d.qpos, dtype=torch.float32))


def test_reads_are_torch_float32(sim: CpuSim) -> None:
    _start(sim)
    st = sim.step(10)
    assert st.qpos.dtype == torch.float32 and st.qpos.shape == (N, 35)
    assert st.qvel.shape == (N, 32) and st.motor_torque.shape == (N, 10)
    assert st.sensors["left-foot-force"].shape == (N, 3)
    assert not st.diverged.any()


def test_partial_reset_leaves_others(sim: CpuSim) -> None:
    _start(sim)
    sim.step(100)
    before = sim._qpos.copy()
    q = torch.tensor(NOMINAL_QPOS).expand(1, -1).clone()
    sim.reset(torch.tensor([2]), q, torch.zeros(1, 32), torch.tensor(NEUTRAL)[None])
    np.testing.assert_array_equal(sim._qpos[[0, 1, 3]], before[[0, 1, 3]])
    np.testing.assert_allclose(sim._qpos[2], NOMINAL_QPOS)
    assert float(sim._time[2]) == 0.0


@pytest.mark.parametrize("dof", [0, 2])
def test_diverging_world_is_flagged_and_isolated(dof: int) -> None:
    """MuJoCo resets a blown-up world to an upright, finite pose and steps on: it is flagged
    all the same, at DOF 0 (its warning's `lastinfo` is 0) as at any other, and again when it
    blows up a second time before the caller resets it (MuJoCo's reset clears the counters)."""
    sim = CpuSim(3, 2)
    _start(sim)
    ref = CpuSim(3, 2)
    _start(ref)
    sim._qvel[1, dof] = np.nan  # poison world 1
    st = sim.step(20)
    st_ref = ref.step(20)
    assert st.diverged.tolist() == [False, True, False]
    assert torch.isfinite(st.qpos).all()  # what MuJoCo's reset leaves: only the flag tells
    for w in (0, 2):
        assert torch.equal(st.qpos[w], st_ref.qpos[w])
    assert not sim.step(20).diverged.any()
    sim._qvel[1, dof] = np.nan  # again, no caller reset in between
    assert sim.step(20).diverged.tolist() == [False, True, False]
    # the flagged world is reset by the caller and runs again
    q = torch.tensor(NOMINAL_QPOS)[None]
    sim.reset(torch.tensor([1]), q, torch.zeros(1, 32), torch.tensor(NEUTRAL)[None])
    assert not sim.step(20).diverged.any()


def test_a_world_mujoco_raised_in_is_flagged() -> None:
    """A MuJoCo error in one world (mujoco.batch's SimulationError: that world kept its
    state, the others ran) flags that world alone."""

    class Raising:
        def __init__(self, batch) -> None:
            self._batch = batch

        def __getattr__(self, name: str):
            return getattr(self._batch, name)

        def step(self, **kw) -> None:
            self._batch.step(**kw)
            raise mujoco.batch.SimulationError(np.array([2]), "mj_stackAlloc: out of memory")

    sim = CpuSim(3, 1)
    _start(sim)
    sim.batch = Raising(sim.batch)
    assert sim.step(4).diverged.tolist() == [False, False, True]


def test_a_warning_flags_every_read_of_that_step() -> None:
    """A MuJoCo warning that does not reset the world (NaN ctrl: MuJoCo zeroes it and steps on)
    flags the step's world, and `read()` of the same state says so again (reads are
    idempotent, as on Warp); the next clean step clears it."""
    sim = CpuSim(3, 1)
    _start(sim)
    targets = torch.tensor(NEUTRAL).expand(3, -1).clone()
    targets[1, 0] = float("nan")
    sim.set_targets(targets)
    assert sim.step(5).diverged.tolist() == [False, True, False]
    assert sim.read().diverged.tolist() == [False, True, False]
    sim.set_targets(torch.tensor(NEUTRAL).expand(3, -1))
    assert not sim.step(5).diverged.any()


def test_a_non_finite_state_is_flagged_on_read() -> None:
    """State that is not finite when read (written from outside, or a backend that does not
    reset a blown-up world) is flagged, whatever MuJoCo's counters say."""
    sim = CpuSim(3, 1)
    _start(sim)
    sim._qpos[0, 3] = np.inf
    sim._qvel[2, 0] = np.nan
    assert sim.read().diverged.tolist() == [True, False, True]


def test_deterministic() -> None:
    out = []
    for _ in range(2):
        s = CpuSim(2, 2)
        _start(s)
        g = torch.Generator().manual_seed(3)
        s.randomize(torch.arange(2), sample_params(RandomizationConfig(), 2, 26, 32, g))
        for _ in range(5):
            s.set_targets(torch.tensor(NEUTRAL) + 0.2 * torch.randn((2, 10), generator=g))
            st = s.step(50)
        out.append(st.qpos)
    assert torch.equal(out[0], out[1])


KNOBS = {
    "friction_scale": lambda p: p["friction_scale"].fill_(0.2),
    "mass_scale": lambda p: p["mass_scale"].fill_(1.25),
    "com_offset": lambda p: p["com_offset"].fill_(0.01),
    "damping_scale": lambda p: p["damping_scale"].fill_(3.5),
    "spring_scale": lambda p: p["spring_scale"].fill_(0.5),
    "kp_scale": lambda p: p["kp_scale"].fill_(0.5),
    "kd_scale": lambda p: p["kd_scale"].fill_(3.0),
    "torque_efficiency": lambda p: p["torque_efficiency"].fill_(0.5),
    "contact_stiffness_scale": lambda p: p["contact_stiffness_scale"].fill_(3.0),
}


@pytest.mark.parametrize("knob", sorted(KNOBS))
def test_each_randomization_knob_changes_dynamics(knob: str) -> None:
    """World 1 gets the knob changed, world 0 stays nominal; their trajectories must differ."""
    sim = CpuSim(2, 1)
    nb, nv = sim.model.nbody, sim.model.nv
    p = nominal_params(2, nb, nv)
    changed = nominal_params(1, nb, nv)
    KNOBS[knob](changed)
    for k in p:
        p[k][1] = changed[k][0]
    sim.randomize(torch.arange(2), p)
    _start(sim)
    # push the robot so contact, damping and PD all act
    g = torch.Generator().manual_seed(0)
    for _ in range(8):
        sim.set_targets(torch.tensor(NEUTRAL) + 0.3 * torch.randn((1, 10), generator=g))
        st = sim.step(50)
    diff = (st.qpos[0] - st.qpos[1]).abs().max()
    assert diff > 1e-4, f"{knob} had no effect (max |dq| = {diff})"


def test_unknown_knob_rejected(sim: CpuSim) -> None:
    with pytest.raises(ValueError, match="unknown randomization parameter"):
        sim.randomize(torch.arange(N), {"gravity_scale": torch.ones(N)})


def test_bad_randomization_range() -> None:
    with pytest.raises(ValueError, match="friction"):
        RandomizationConfig(friction=(1.2, 0.8))
    with pytest.raises(ValueError, match="com"):
        RandomizationConfig(com=0.5)


def test_load_scales_every_body_of_a_world_and_keeps_the_other_draws() -> None:
    base = sample_params(RandomizationConfig(), 64, 26, 32, torch.Generator().manual_seed(3))
    heavy_cfg = RandomizationConfig(load=(1.15, 1.25))
    heavy = sample_params(heavy_cfg, 64, 26, 32, torch.Generator().manual_seed(3))
    for k in base:  # the load factor is drawn last: every other draw is the same
        if k != "mass_scale":
            assert torch.equal(base[k], heavy[k]), k
    factor = heavy["mass_scale"] / base["mass_scale"]  # one factor per world, all bodies
    assert torch.allclose(factor, factor[:, :1].expand_as(factor))
    assert float(factor.min()) >= 1.15 and float(factor.max()) <= 1.25
    with pytest.raises(ValueError, match="load"):
        RandomizationConfig(load=(1.2, 1.1))


def test_load_prob_mixes_nominal_and_loaded_worlds() -> None:
    n = 400
    base = sample_params(RandomizationConfig(), n, 26, 32, torch.Generator().manual_seed(5))
    full = sample_params(
        RandomizationConfig(load=(1.15, 1.25)), n, 26, 32, torch.Generator().manual_seed(5)
    )
    mix_cfg = RandomizationConfig(load=(1.15, 1.25), load_prob=0.25)
    mix = sample_params(mix_cfg, n, 26, 32, torch.Generator().manual_seed(5))
    factor = (mix["mass_scale"] / base["mass_scale"])[:, 0]
    loaded = factor > 1.01
    # a loaded world carries the same factor as the unmixed draw; the others stay at 1
    torch.testing.assert_close(mix["mass_scale"][loaded], full["mass_scale"][loaded])
    torch.testing.assert_close(factor[~loaded], torch.ones(int((~loaded).sum())))
    assert 0.15 < float(loaded.float().mean()) < 0.35
    none = sample_params(
        RandomizationConfig(load=(1.15, 1.25), load_prob=0.0),
        n,
        26,
        32,
        torch.Generator().manual_seed(5),
    )
    torch.testing.assert_close(none["mass_scale"], base["mass_scale"])
    with pytest.raises(ValueError, match="load_prob=1.5"):
        RandomizationConfig(load_prob=1.5)


def test_delay_knob_takes_effect_and_buffers_start_full() -> None:
    from cassie_dash.model.mjcf import ModelConfig

    sim = CpuSim(3, 1, ModelConfig(delay_steps=6))
    p = {"delay_s": torch.tensor([0.003, 0.001, 0.0])}
    sim.randomize(torch.arange(3), p)
    _start(sim)
    # right after a reset the delayed target is the reset target, not 0 rad: no kick
    st = sim.step(1)
    ref = CpuSim(1, 1)
    _start(ref)
    st_ref = ref.step(1)
    assert torch.allclose(st.motor_torque[0], st_ref.motor_torque[0], atol=1e-3)
    # a step in the target reaches the torque after the world's own delay
    before = st.motor_torque[:, 2]
    sim.set_targets(torch.tensor(NEUTRAL).expand(3, -1) + 0.3)
    torques = torch.stack([sim.step(1).motor_torque[:, 2] for _ in range(8)])
    first_change = (torques - before).abs().gt(5.0).float().argmax(0)
    assert first_change[2] < first_change[1] < first_change[0]
    with pytest.raises(ValueError, match="delay_s"):
        sim.randomize(torch.arange(3), {"delay_s": torch.full((3,), 0.01)})


def test_a_world_reset_to_nominal_or_a_delay_free_draw_keeps_no_delay() -> None:
    """Both the nominal set and a draw from a config without a delay range carry a zero delay,
    so a world randomized with a delay before is not left with it."""
    from cassie_dash.model.mjcf import ModelConfig

    sim = CpuSim(2, 1, ModelConfig(delay_steps=6))
    nb, nv = sim.model.nbody, sim.model.nv
    sim.randomize(torch.arange(2), {"delay_s": torch.tensor([0.002, 0.001])})
    assert sim.model_of(0).actuator_delay.min() > 0 and sim.model_of(1).actuator_delay.min() > 0
    sim.randomize(torch.tensor([0]), nominal_params(1, nb, nv))
    drawn = sample_params(RandomizationConfig(), 1, nb, nv, torch.Generator().manual_seed(0))
    sim.randomize(torch.tensor([1]), drawn)
    assert sim.model_of(0).actuator_delay.max() == 0 and sim.model_of(1).actuator_delay.max() == 0
