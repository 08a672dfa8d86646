"""MuJoCo Warp backend (`WarpSim`) against the CPU backend, on Warp's CPU device.

Skipped without the `gpu` extra. Everything runs at 2 worlds and tens of substeps: Warp on the
CPU is slow, and the first run compiles its kernels (~30 s, cached in ~/.cache/warp after;
the whole file then takes ~6 s).

Tolerances (float32 Warp vs float64 MuJoCo C from the same state): float32 keeps ~7 digits and
the Newton solver (6 iterations) stops at a float32-limited residual, so each substep's
constraint forces differ by ~1e-4 relative. Measured over 10-40 substeps, with every knob
below: |dqpos| <= 5e-7, |dqvel| <= 8e-5 rad/s, torques <= 2.3e-4 N m, foot forces <= 8e-3 N
(of 5-20 N). The bounds (1e-5, 1e-3, 1e-3, 5e-2) are 5-20x those: a wrong parameter slot, a
missed substep or a stale sensor (>= 1e-2) fails. A foot that sits exactly on the contact
threshold can make contact in one backend a substep earlier than in the other, after which
the two trajectories separate by ~1e-2 (seen at 15-20 substeps with kd x3 or efficiency x0.5);
that is why the knob tests compare 10 substeps.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cassie_dash.sim.randomize import PARAM_NAMES

pytest.importorskip("mujoco_warp")

from cassie_dash.model.constants import NEUTRAL, NOMINAL_QPOS  # noqa: E402
from cassie_dash.model.mjcf import ModelConfig  # noqa: E402
from cassie_dash.sim.cpu import CpuSim  # noqa: E402
from cassie_dash.sim.randomize import nominal_params  # noqa: E402
from cassie_dash.sim.warp import WarpSim  # noqa: E402

N = 2
QPOS_TOL, QVEL_TOL = 1e-5, 1e-3
FORCE_TOL, TORQUE_TOL = 5e-2, 1e-3
TARGETS = torch.tensor(NEUTRAL) + 0.1 * torch.sin(torch.arange(10.0))


def _start(sim, targets: torch.Tensor | None = None) -> None:
    n = sim.num_worlds
    sim.randomize(torch.arange(n), nominal_params(n, sim.model.nbody, sim.model.nv))
    sim.reset(
        torch.arange(n),
        torch.tensor(NOMINAL_QPOS).expand(n, -1),
        torch.zeros(n, sim.model.nv),
        torch.tensor(NEUTRAL).expand(n, -1) if targets is None else targets,
    )


def _assert_close(a, b, what: str = "") -> None:
    """Warp state `a` vs CPU state `b` within the float32 tolerances above."""
    dq = (a.qpos - b.qpos).abs().max().item()
    dv = (a.qvel - b.qvel).abs().max().item()
    assert dq < QPOS_TOL and dv < QVEL_TOL, f"{what}: |dqpos|={dq:.3g}, |dqvel|={dv:.3g}"
    dt = (a.motor_torque - b.motor_torque).abs().max().item()
    assert dt < TORQUE_TOL, f"{what}: |dtorque|={dt:.3g}"
    for name, x in a.sensors.items():
        tol = FORCE_TOL if name.endswith("-force") else QVEL_TOL
        err = (x - b.sensors[name]).abs().max().item()
        assert err < tol, f"{what}: sensor {name} differs by {err:.3g}"
    assert torch.allclose(a.time, b.time)


@pytest.fixture(scope="module")
def pair() -> tuple[WarpSim, CpuSim]:
    cfg = ModelConfig()  # dcmotor drives (torque-speed limit), as trained
    return WarpSim(N, 1, cfg, device="cpu"), CpuSim(N, 1, cfg)


def test_matches_cpu_after_reset_and_20_substeps(pair) -> None:
    ws, cs = pair
    for s in pair:
        _start(s)
    _assert_close(ws.read(), cs.read(), "after reset")
    for s in pair:
        s.set_targets(TARGETS.expand(N, -1))
    a, b = ws.step(20), cs.step(20)
    _assert_close(a, b, "after 20 substeps")
    assert not a.diverged.any()
    a, b = ws.step(20), cs.step(20)  # a second call continues the same trajectory
    _assert_close(a, b, "after 40 substeps")


def test_reads_are_float32_on_the_device_and_sensors_match(pair) -> None:
    ws, cs = pair
    _start(ws)
    st = ws.step(2)
    ref = cs.read()
    assert st.qpos.shape == (N, 35) and st.qvel.shape == (N, 32)
    assert st.motor_torque.shape == (N, 10) and st.time.shape == (N,)
    assert st.diverged.dtype == torch.bool and st.diverged.shape == (N,)
    for t in (st.qpos, st.qvel, st.motor_torque, st.time, *st.sensors.values()):
        assert t.dtype == torch.float32 and t.device == ws.device
    assert list(st.sensors) == list(ref.sensors)
    assert {k: v.shape for k, v in st.sensors.items()} == {
        k: v.shape for k, v in ref.sensors.items()
    }
    assert ws.physics_dt == cs.physics_dt and ws.model.nq == cs.model.nq
    # state reads are copies, not views that the next step overwrites
    q = st.qpos.clone()
    ws.step(2)
    assert torch.equal(st.qpos, q)


def test_nan_world_is_flagged_and_the_other_is_unaffected(pair) -> None:
    ws, _ = pair
    _start(ws, TARGETS.expand(N, -1))
    clean = ws.step(10)
    _start(ws, TARGETS.expand(N, -1))
    qvel = torch.zeros(N, ws.model.nv)
    qvel[0, 7] = float("nan")
    ws.reset(torch.tensor([0]), torch.tensor(NOMINAL_QPOS)[None], qvel[:1], TARGETS[None])
    st = ws.step(10)
    assert st.diverged.tolist() == [True, False]
    assert torch.equal(st.qpos[1], clean.qpos[1]) and torch.equal(st.qvel[1], clean.qvel[1])
    # the caller resets the diverged world; it then steps normally
    ws.reset(torch.tensor([0]), torch.tensor(NOMINAL_QPOS)[None], qvel[1:], TARGETS[None])
    st = ws.step(10)
    assert not st.diverged.any() and torch.isfinite(st.qpos).all()


def test_contacts_are_one_pool_whose_overflow_flags_every_world() -> None:
    """`nconmax` sizes a pool of nconmax * N contacts shared by the worlds: a world may use more
    than nconmax, and an overflow of the pool flags every world, even one without contacts."""
    q = torch.tensor(NOMINAL_QPOS).expand(N, -1).clone()
    q[0, 2] += 2.0  # world 0 in the air, world 1 standing with its feet pressed in (4 contacts)
    q[1, 2] -= 0.004
    for nconmax, flagged in ((2, [False, False]), (1, [True, True])):
        ws = WarpSim(N, 1, ModelConfig(), device="cpu", nconmax=nconmax)
        ws.reset(torch.arange(N), q, torch.zeros(N, ws.model.nv), TARGETS.expand(N, -1))
        assert ws.step(1).diverged.tolist() == flagged, nconmax


def _knob(name: str, sim) -> dict[str, torch.Tensor]:
    """Nominal parameters, with knob `name` far from nominal in world 0 only."""
    m = sim.model
    p = nominal_params(N, m.nbody, m.nv)
    value = {
        "friction_scale": 0.1,
        "mass_scale": 1.5,
        "com_offset": 0.03,
        "damping_scale": 4.0,
        "spring_scale": 0.5,
        "kp_scale": 0.5,
        "kd_scale": 3.0,
        "torque_efficiency": 0.5,
        "contact_stiffness_scale": 10.0,
    }[name]
    if name == "com_offset":
        p[name][0] = value
    else:
        p[name][0] = value * p[name][0]
    return p


KNOBS = tuple(n for n in PARAM_NAMES if n != "delay_s")  # delay: its own test


@pytest.mark.parametrize("name", KNOBS)
def test_randomization_knob_changes_dynamics_as_on_the_cpu(pair, name: str) -> None:
    """World 0 gets the knob, world 1 is nominal: world 0 moves differently, and both worlds
    match the CPU backend given the same parameters (the knob lands in the right field)."""
    ws, cs = pair
    for s in pair:
        _start(s, TARGETS.expand(N, -1))
        s.randomize(torch.arange(N), _knob(name, s))
        s.reset(
            torch.arange(N),
            torch.tensor(NOMINAL_QPOS).expand(N, -1),
            torch.zeros(N, s.model.nv),
            TARGETS.expand(N, -1),
        )
    a, b = ws.step(10), cs.step(10)
    _assert_close(a, b, name)
    effect = (a.qvel[0] - a.qvel[1]).abs().max().item()
    assert effect > 5 * QVEL_TOL, f"{name}: world 0 moved like world 1 (|dqvel|={effect:.3g})"


def test_model_of_and_data_of(pair) -> None:
    ws, _ = pair
    _start(ws)
    ws.randomize(torch.tensor([1]), {"friction_scale": torch.tensor([0.5])})
    ws.step(3)
    m0, m1 = ws.model_of(0), ws.model_of(1)
    floor = ws.model.geom("floor").id
    assert m0.geom_friction[floor, 0] == pytest.approx(ws.model.geom_friction[floor, 0])
    assert m1.geom_friction[floor, 0] == pytest.approx(0.5 * ws.model.geom_friction[floor, 0])
    d1 = ws.data_of(1)
    st = ws.read()
    np.testing.assert_allclose(d1.qpos, st.qpos[1].double().numpy(), atol=1e-6)
    np.testing.assert_allclose(d1.sensordata, ws._sd[1].double().numpy(), atol=1e-6)
    with pytest.raises(ValueError, match="world=2"):
        ws.data_of(2)


def test_bad_arguments(pair) -> None:
    ws, _ = pair
    with pytest.raises(ValueError, match="num_worlds=0"):
        WarpSim(0, device="cpu")
    with pytest.raises(ValueError, match="unknown randomization"):
        ws.randomize(torch.arange(N), {"gravity_scale": torch.ones(N)})
    with pytest.raises(ValueError, match="delay_s"):  # this model has no delay buffer
        ws.randomize(torch.arange(N), {"delay_s": torch.full((N,), 0.001)})
    with pytest.raises(ValueError, match="substeps=0"):
        ws.step(0)


def test_general_pd_and_delay_match_cpu() -> None:
    """The portable drive (`general` PD) and per-world PD-target delay, against the CPU."""
    cfg = ModelConfig(torque_speed_limit=False, delay_steps=4)
    ws, cs = WarpSim(N, 1, cfg, device="cpu"), CpuSim(N, 1, cfg)
    delay = torch.tensor([0.0, 4 * cfg.timestep])
    for s in (ws, cs):
        _start(s, TARGETS.expand(N, -1))
        s.randomize(torch.arange(N), {"delay_s": delay})
        s.reset(
            torch.arange(N),
            torch.tensor(NOMINAL_QPOS).expand(N, -1),
            torch.zeros(N, s.model.nv),
            torch.tensor(NEUTRAL).expand(N, -1),
        )
        s.set_targets(TARGETS.expand(N, -1))
    a, b = ws.step(20), cs.step(20)
    _assert_close(a, b, "general PD + delay")
    assert (a.qvel[0] - a.qvel[1]).abs().max().item() > 10 * QVEL_TOL  # the delay acts


def test_task_runs_on_warp() -> None:
    """The task layer runs unchanged on the Warp backend (interface check), on the training
    physics (12 substeps of 480 Hz per 40 Hz policy step)."""
    from cassie_dash.commands.train import TRAIN_SUBSTEPS, training_model
    from cassie_dash.tasks.run import RunTask, RunTaskConfig

    cfg = RunTaskConfig(num_envs=N, nthread=1, substeps=TRAIN_SUBSTEPS, model=training_model())
    env = RunTask(cfg, sim=WarpSim(N, 1, cfg.model, device="cpu"))
    for _ in range(3):
        obs, rew, dones, extras = env.step(torch.zeros(N, 10))
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    assert obs["policy"].device == env.device == torch.device("cpu")


def test_graph_replay_equals_eager_launches(pair) -> None:
    """The captured-graph path (what CUDA runs; Warp also replays graphs on the CPU) gives the
    eager path's numbers exactly, over resets, randomization and repeated replays."""
    eager = pair[0]
    graphed = WarpSim(N, 1, ModelConfig(), device="cpu", graph=True)
    for s in (eager, graphed):
        _start(s, TARGETS.expand(N, -1))
    states = {id(s): [] for s in (eager, graphed)}
    for k in range(4):
        for s in (eager, graphed):
            if k == 2:  # a reset of one world with new dynamics between replays
                s.randomize(torch.tensor([1]), {"kp_scale": torch.full((1, 10), 0.7)})
                s.reset(
                    torch.tensor([1]),
                    torch.tensor(NOMINAL_QPOS)[None],
                    torch.zeros(1, s.model.nv),
                    TARGETS[None],
                )
            s.set_targets(TARGETS.expand(N, -1) + 0.05 * k)
            states[id(s)].append(s.step(5))
    assert len(graphed._graphs) >= 2  # step and reset sequences were captured and replayed
    for a, b in zip(states[id(graphed)], states[id(eager)], strict=True):
        assert torch.equal(a.qpos, b.qpos) and torch.equal(a.qvel, b.qvel)
        for name in a.sensors:
            assert torch.equal(a.sensors[name], b.sensors[name]), name


@pytest.mark.slow
def test_gpu_script_dry_run(tmp_path) -> None:
    """tools/gpu_run.sh as docs/GPU.md has it dry-run before a lease (on Warp's CPU device, no
    install): it benches the simulator and the task, resumes the shipped policy, trains until
    its budget and leaves the checkpoint, metrics and logs in $OUT (~2 min)."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    from cassie_dash.learn.checkpoint import load_checkpoint

    root = Path(__file__).resolve().parents[1]
    env = os.environ | {"SKIP_INSTALL": "1", "DEVICE": "cpu", "PY": sys.executable}
    env |= {"OUT": str(tmp_path / "out"), "RUN": str(tmp_path / "run")}  # not /tmp/run
    r = subprocess.run(
        ["bash", "tools/gpu_run.sh", "4", "160"], cwd=root, env=env, capture_output=True,
        text=True, timeout=400,
    )  # fmt: skip
    out = tmp_path / "out"
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    bench = [line for line in (out / "bench.log").read_text().splitlines() if line.startswith("{")]
    assert [json.loads(line)["what"] for line in bench] == ["sim", "task"]
    shipped = load_checkpoint(root / "policies/run/checkpoint.pt")
    trained = load_checkpoint(out / "checkpoint.pt")
    assert trained["iteration"] > shipped["iteration"]
    log = (out / "train.log").read_text()
    assert "time budget" in log and "with the settings it was trained with" in log
    # it went on with the shipped policy's task, not today's from-scratch defaults
    was, now = (json.loads(c["config_json"])["env"] for c in (shipped, trained))
    for key in ("weights", "fall_penalty", "push", "randomization", "action_clip"):
        assert now[key] == was[key], key
