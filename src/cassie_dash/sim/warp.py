"""GPU backend: N Cassie worlds in MuJoCo Warp (``mujoco-warp==4.0.0``, ``pip install .[gpu]``).

Same contract as `cassie_dash.sim.cpu.CpuSim` (see `backend.SimBackend`): every tensor crossing
the boundary is a torch tensor `(N, ...)` on `self.device`. Simulator state lives in Warp arrays
on that device; `qpos`, `qvel`, `ctrl`, `sensordata`, ... are zero-copy torch views of them
(`wp.to_torch`), so a GPU training loop never copies state to the host. On `device="cpu"` the
same code runs on MuJoCo Warp's CPU path, for tests and development only (measured on the
2-core dev machine: 10-50x slower than `CpuSim` with eager launches, ~3x with `graph=True`).

Physics, compared with `CpuSim` (MuJoCo C, float64)
---------------------------------------------------
- MuJoCo Warp computes in float32. Trajectories from the same state agree to ~1e-5 over tens of
  substeps, then drift apart like any chaotic contact system (see tests/test_sim_warp.py).
- Both drive variants of `ModelConfig` run: MuJoCo Warp 4.0.0 implements the ``dcmotor``
  actuator (gain, bias and dynamics type DCMOTOR) as well as the plain ``general`` PD
  (``torque_speed_limit=False``). Actuator delay (``delay_steps``), the ``contact`` sensors
  (``data="force" reduce="netforce"`` and ``data="found"``), framepos/framequat/framelinvel,
  gyro, accelerometer, jointpos/jointvel, the Newton solver, pyramidal cones, Euler and the
  connect equalities are all supported; `put_model` raises NotImplementedError for anything
  it does not support, so an unsupported model fails at construction, never silently.
- Timing of reads matches `CpuSim` (`mujoco.batch` with ``stage=mjSTAGE_VEL``): after
  `step(k)` the position/velocity quantities and sensors (contact counts ``*-found`` and
  ``floor-contacts`` included: MuJoCo computes them at the position stage) describe the new
  state, and the acceleration-stage sensors (``*-foot-force``, accelerometer) and
  `motor_torque` describe the state before the last substep. One extra position+velocity pass
  per `step` (1/k of a substep) pays for that.
- Buffers have fixed sizes: `njmax` constraint rows per world, and one pool of `nconmax *
  num_worlds` contacts that all worlds share (a stand needs 4 contacts and ~30 rows). An
  overflow truncates them, so it is divergence: of that world (rows) or of every world (pool).

Divergence: MuJoCo Warp has no warning counters and does not reset a world whose state blows up
(MuJoCo C does). A world is flagged `diverged` when its qpos, qvel or sensors are non-finite or
MuJoCo Warp raised a capacity-overflow bit for it (``Data.overflow``, cleared every `step`;
the solver's iteration-limit bits are not failures and are ignored). The caller resets it; NaNs
do not leak into the other worlds (tested).

Randomization: every knob of `randomize.PARAM_NAMES` is applied per world, through MuJoCo Warp's
batched model fields (`put_model(batch_sizes=...)`): geom_friction, geom_solref, dof_damping,
jnt_stiffness, actuator_gainprm/biasprm (through `kinematics.write_pd_gains`), actuator_delay,
body_mass/body_inertia/body_ipos (+ `set_const` for subtree masses and the inverse weights the
solver's regularization uses). A knob this backend could not apply would raise
NotImplementedError naming it.

GPU execution: on CUDA the substep loop of `step(k)` (and the reset and set_const sequences)
is captured into a CUDA graph on its second call for each `k` and replayed afterwards (the
first call runs eagerly and compiles/loads the kernels; MuJoCo Warp's solver loop uses graph
conditionals). Warp work runs on a stream of its own; each public method first makes it wait
for the caller's current torch stream, and makes the caller's stream wait for it before
returning, so tensors can be used right away on any torch stream. On the CPU the loop is plain
Python over Warp launches by default; `graph=True` makes Warp (>= 1.19) record and replay it
there too, which the tests use to check the captured path against the eager one (bit-equal).
"""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Callable, Iterator

import mujoco
import numpy as np
import torch

from cassie_dash.model.kinematics import pd_gains, write_pd_gains
from cassie_dash.model.mjcf import ModelConfig, load_model
from cassie_dash.sim.backend import SimState
from cassie_dash.sim.cpu import SPRING_JOINTS, _history_basis
from cassie_dash.sim.randomize import PARAM_NAMES, check_delay, check_names

try:  # the optional `gpu` extra
    import mujoco_warp as mjw
    import warp as wp
except ImportError as _err:  # pragma: no cover - exercised only without the extra
    mjw = None
    wp = None
    _IMPORT_ERROR: ImportError | None = _err
else:
    _IMPORT_ERROR = None

#: Model fields made per-world (the randomization knobs and what `set_const` derives from them).
BATCHED_FIELDS = (
    "geom_friction",
    "geom_solref",
    "dof_damping",
    "jnt_stiffness",
    "actuator_gainprm",
    "actuator_biasprm",
    "actuator_delay",
    "body_mass",
    "body_inertia",
    "body_ipos",
    "body_subtreemass",
    "body_invweight0",
    "dof_invweight0",
    "actuator_acc0",
)

#: Randomization knobs this backend applies: the whole vocabulary of `sim.randomize`.
SUPPORTED_PARAMS = PARAM_NAMES


def available() -> bool:
    """Whether MuJoCo Warp is importable (the `gpu` extra is installed)."""
    return _IMPORT_ERROR is None


def _failure_bits() -> int:
    """Overflow bits that mean wrong physics (capacity overflows), not the solver's limits."""
    o = mjw.OverflowType
    return int(o.ALL) & ~int(o.ITERATIONS) & ~int(o.LS_ITERATIONS)


class WarpSim:
    """`SimBackend` on MuJoCo Warp; tensors stay on `device` ("cuda:0" or "cpu")."""

    def __init__(
        self,
        num_worlds: int,
        nthread_unused: int = 1,
        model_cfg: ModelConfig | None = None,
        device: str | torch.device = "cuda:0",
        *,
        nconmax: int = 16,
        njmax: int = 64,
        graph: bool | None = None,
    ):
        """`nthread_unused` keeps `CpuSim`'s signature. `nconmax`: contacts per world in the
        shared pool; `njmax`: constraint rows per world (overflow -> diverged). `graph`: capture
        and replay graphs (default: on for CUDA, off on the CPU)."""
        if _IMPORT_ERROR is not None:
            raise ImportError(
                "WarpSim needs MuJoCo Warp: pip install -e '.[gpu]' (mujoco-warp==4.0.0)"
            ) from _IMPORT_ERROR
        if num_worlds < 1:
            raise ValueError(f"num_worlds={num_worlds}: need at least 1")
        if nconmax < 1 or njmax < 1:
            raise ValueError(f"nconmax={nconmax}, njmax={njmax}: need at least 1 each")
        del nthread_unused
        self.model_cfg = model_cfg or ModelConfig()
        self.model = load_model(self.model_cfg)
        self.num_worlds = num_worlds
        self.device = torch.device(device)
        if self.device.type == "cuda" and self.device.index is None:
            self.device = torch.device("cuda", torch.cuda.current_device())
        if self.device.type not in ("cuda", "cpu"):
            raise ValueError(f"device={device!r}: expected 'cuda[:i]' or 'cpu'")
        self.physics_dt = float(self.model.opt.timestep)
        self.wp_device = wp.get_device(str(self.device))
        self._cuda = self.wp_device.is_cuda
        self._graph = self._cuda if graph is None else bool(graph)
        self._graphs: dict[object, object] = {}
        self._warm: set[object] = set()
        if self._cuda:
            if not wp.is_mempool_enabled(self.wp_device):  # allocations inside graph capture
                wp.set_mempool_enabled(self.wp_device, True)
            self._wstream = wp.Stream(self.wp_device)
            self._tstream = wp.stream_to_torch(self._wstream)

        m, n = self.model, num_worlds
        with self._scope(wait=False):
            self.mw = mjw.put_model(m, batch_sizes={f: n for f in BATCHED_FIELDS})
            self.mw.opt.warn_overflow = _failure_bits()  # no print per iteration-limit hit
            self.dw = mjw.make_data(m, nworld=n, nconmax=nconmax, njmax=njmax)
            self._mask = torch.zeros(n, dtype=torch.bool, device=self.device)
            self._mask_wp = wp.from_torch(self._mask, dtype=wp.bool)
        t = wp.to_torch
        d, mw = self.dw, self.mw
        self._qpos, self._qvel, self._ctrl = t(d.qpos), t(d.qvel), t(d.ctrl)
        self._time, self._act_force, self._sd = t(d.time), t(d.actuator_force), t(d.sensordata)
        self._overflow = t(d.overflow)
        self._history = t(d.history) if m.nhistory > 0 else None
        self._mf = {f: t(getattr(mw, f)) for f in BATCHED_FIELDS}

        f32 = {"dtype": torch.float32, "device": self.device}
        self.actuator_gear = torch.tensor(m.actuator_gear[:, 0], **f32)
        self.sensor_slices = {
            m.sensor(i).name: slice(int(m.sensor_adr[i]), int(m.sensor_adr[i] + m.sensor_dim[i]))
            for i in range(m.nsensor)
        }
        self._spring_jnt = torch.tensor([m.joint(j).id for j in SPRING_JOINTS], device=self.device)
        self._nominal = {
            "geom_friction": torch.tensor(m.geom_friction, **f32),
            "geom_solref": torch.tensor(m.geom_solref, **f32),
            "dof_damping": torch.tensor(m.dof_damping, **f32),
            "jnt_stiffness": torch.tensor(m.jnt_stiffness, **f32),
            "body_mass": torch.tensor(m.body_mass, **f32),
            "body_inertia": torch.tensor(m.body_inertia, **f32),
            "body_ipos": torch.tensor(m.body_ipos, **f32),
        }
        self._kp0, self._kd0 = pd_gains(m)
        self._hist_basis = None
        if m.nhistory > 0:
            t0, basis = _history_basis(m)
            self._hist_basis = (torch.tensor(t0, **f32), torch.tensor(basis, **f32))
        self._fail_bits = _failure_bits()
        self._failed = torch.zeros(n, dtype=torch.bool, device=self.device)
        with self._scope():  # a consistent state before the first reset
            self._launch("forward", lambda: mjw.forward(self.mw, self.dw))

    # --- streams, graphs --------------------------------------------------------------------
    @contextlib.contextmanager
    def _scope(self, wait: bool = True) -> Iterator[None]:
        """Run Warp (and our torch ops) on our device/stream, ordered after and before the
        caller's current torch stream."""
        if not self._cuda:
            with wp.ScopedDevice(self.wp_device):
                yield
            return
        caller = torch.cuda.current_stream(self.device)
        if wait:
            self._tstream.wait_stream(caller)
        with (
            wp.ScopedDevice(self.wp_device),
            wp.ScopedStream(self._wstream),
            torch.cuda.stream(self._tstream),
        ):
            yield
        caller.wait_stream(self._tstream)

    def _launch(self, key: object, fn: Callable[[], None]) -> None:
        """Run `fn` (Warp launches only); on CUDA, replay it as a graph from its second call."""
        if not self._graph:
            fn()
            return
        graph = self._graphs.get(key)
        if graph is None:
            if key not in self._warm:  # first call: compile/load the kernels eagerly
                fn()
                self._warm.add(key)
                return
            stream = self._wstream if self._cuda else None
            with wp.ScopedCapture(device=self.wp_device, stream=stream) as cap:
                fn()
            graph = self._graphs[key] = cap.graph
        wp.capture_launch(graph, stream=self._wstream if self._cuda else None)

    # --- state ------------------------------------------------------------------------------
    def reset(
        self, ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor, targets: torch.Tensor
    ) -> None:
        idx = self._ids(ids)
        if idx.numel() == 0:
            return
        f32 = {"dtype": torch.float32, "device": self.device}
        with self._scope():
            self._mask.zero_()
            self._mask[idx] = True
            keep_sd, keep_af = self._sd.clone(), self._act_force.clone()
            self._launch("reset", lambda: mjw.reset_data(self.mw, self.dw, self._mask_wp))
            self._qpos[idx] = qpos.detach().to(**f32)
            self._qvel[idx] = qvel.detach().to(**f32)
            ctrl = targets.detach().to(**f32).expand(idx.numel(), -1)
            self._ctrl[idx] = ctrl
            if self._hist_basis is not None:  # delay buffers start full of the reset targets
                t0, basis = self._hist_basis
                self._history[idx] = t0[None] + ctrl @ basis
            self._launch("forward", lambda: mjw.forward(self.mw, self.dw))
            # forward ran in every world: the others keep their last step's acc-stage reads
            other = ~self._mask
            self._sd[other] = keep_sd[other]
            self._act_force[other] = keep_af[other]
            self._failed[idx] = False

    def set_targets(self, targets: torch.Tensor) -> None:
        with self._scope():
            self._ctrl.copy_(targets.detach().to(self.device, torch.float32))

    def _substeps(self, k: int) -> None:
        mw, dw = self.mw, self.dw
        dw.overflow.zero_()
        for _ in range(k):
            mjw.step(mw, dw)
        # position/velocity stages and sensors at the new state (as mjSTAGE_VEL on the CPU);
        # the acc-stage sensors keep the values of the last substep
        mjw.fwd_position(mw, dw)
        mjw.sensor_pos(mw, dw)
        mjw.fwd_velocity(mw, dw)
        mjw.sensor_vel(mw, dw)

    def step(self, substeps: int) -> SimState:
        if substeps < 1:
            raise ValueError(f"substeps={substeps}: need at least 1")
        with self._scope():
            self._launch(("step", substeps), lambda: self._substeps(substeps))
            self._failed.copy_((self._overflow & self._fail_bits) != 0)
        return self.read()

    def push(self, ids: torch.Tensor, dv: torch.Tensor) -> None:
        idx = self._ids(ids)
        if idx.numel():
            with self._scope():
                self._qvel[idx, 0:3] += dv.detach().to(self.device, torch.float32)

    def read(self) -> SimState:
        with self._scope():
            qpos, qvel, sd = self._qpos.clone(), self._qvel.clone(), self._sd.clone()
            finite = torch.isfinite(qpos).all(1) & torch.isfinite(qvel).all(1)
            finite &= torch.isfinite(sd).all(1)
            state = SimState(
                qpos=qpos,
                qvel=qvel,
                sensors={k: sd[:, s] for k, s in self.sensor_slices.items()},
                motor_torque=self._act_force * self.actuator_gear,
                time=self._time.clone(),
                diverged=self._failed | ~finite,
            )
        return state

    # --- dynamics randomization -------------------------------------------------------------
    def randomize(self, ids: torch.Tensor, params: dict[str, torch.Tensor]) -> None:
        """Write per-world model fields for worlds `ids` from nominal values and `params`."""
        check_names(params)
        unsupported = sorted(set(params) - set(SUPPORTED_PARAMS))
        if unsupported:
            raise NotImplementedError(f"WarpSim cannot randomize {unsupported}")
        idx = self._ids(ids)
        if idx.numel() == 0:
            return
        p = {k: v.detach().to(self.device, torch.float32) for k, v in params.items()}
        nom, mf = self._nominal, self._mf
        with self._scope():
            if "friction_scale" in p:
                f = nom["geom_friction"][None].repeat(idx.numel(), 1, 1)
                f[..., 0] *= p["friction_scale"][:, None]
                mf["geom_friction"][idx] = f
            if "contact_stiffness_scale" in p:
                s = nom["geom_solref"][None].repeat(idx.numel(), 1, 1)
                s[..., 0] *= p["contact_stiffness_scale"][:, None]
                mf["geom_solref"][idx] = s
            if "damping_scale" in p:
                mf["dof_damping"][idx] = nom["dof_damping"][None] * p["damping_scale"]
            if "spring_scale" in p:
                k = nom["jnt_stiffness"][None].repeat(idx.numel(), 1)
                k[:, self._spring_jnt] *= p["spring_scale"]
                mf["jnt_stiffness"][idx] = k
            if any(n in p for n in ("kp_scale", "kd_scale", "torque_efficiency")):
                self._write_gains(idx, params)
            if "delay_s" in p:
                cap = float(self.model.actuator_history[:, 0].min()) * self.physics_dt
                check_delay(params["delay_s"], cap)
                mf["actuator_delay"][idx] = p["delay_s"][:, None].expand(-1, self.model.nu)
            if "mass_scale" in p or "com_offset" in p:
                ones = torch.ones(idx.numel(), self.model.nbody, device=self.device)
                ms = p.get("mass_scale", ones)
                mf["body_mass"][idx] = nom["body_mass"][None] * ms
                mf["body_inertia"][idx] = nom["body_inertia"][None] * ms[..., None]
                off = p.get("com_offset", torch.zeros((), device=self.device))
                mf["body_ipos"][idx] = nom["body_ipos"][None] + off
                groups = mjw.SetConstGroup.FIXED | mjw.SetConstGroup.INERT0
                self._launch("set_const", lambda: mjw.set_const(self.mw, self.dw, groups))

    def _write_gains(self, idx: torch.Tensor, params: dict[str, torch.Tensor]) -> None:
        """kp/kd/efficiency through `write_pd_gains` (knows both drive variants' slots); tiny
        (n, 10, 10) host round trip at reset time."""
        n = idx.numel()
        p = {k: params[k].detach().cpu().double().numpy() for k in params}
        ones = np.ones((n, self.model.nu))
        eff = p.get("torque_efficiency", ones)
        kp = self._kp0[None] * p.get("kp_scale", ones) * eff
        kd = self._kd0[None] * p.get("kd_scale", ones) * eff
        g = np.broadcast_to(self.model.actuator_gainprm, (n, *self.model.actuator_gainprm.shape))
        b = np.broadcast_to(self.model.actuator_biasprm, (n, *self.model.actuator_biasprm.shape))
        g, b = g.copy(), b.copy()
        write_pd_gains(self.model.actuator_gaintype, g, b, kp, kd)
        self._mf["actuator_gainprm"][idx] = torch.from_numpy(g).to(self.device, torch.float32)
        self._mf["actuator_biasprm"][idx] = torch.from_numpy(b).to(self.device, torch.float32)

    # --- host copies ------------------------------------------------------------------------
    def model_of(self, world: int) -> mujoco.MjModel:
        """A host copy of world `world`'s (randomized) model, e.g. for rendering."""
        self._check_world(world)
        m = copy.deepcopy(self.model)
        with self._scope():
            rows = {f: v[world].detach().cpu().double().numpy() for f, v in self._mf.items()}
        for f in BATCHED_FIELDS[: BATCHED_FIELDS.index("body_ipos") + 1]:  # inputs of set_const
            getattr(m, f)[:] = rows[f]
        mujoco.mj_setConst(m, mujoco.MjData(m))
        return m

    def data_of(self, world: int) -> mujoco.MjData:
        """World `world`'s full MjData, copied to the host (derived fields from its last call)."""
        self._check_world(world)
        d = mujoco.MjData(self.model)
        with self._scope():
            mjw.get_data_into(d, self.model, self.dw, world_id=world)
        return d

    # --- helpers ----------------------------------------------------------------------------
    def _ids(self, ids: torch.Tensor | np.ndarray | None) -> torch.Tensor:
        if ids is None:
            raise ValueError("ids must be given (use torch.arange(N) for all worlds)")
        ids = torch.as_tensor(ids).to(self.device)
        if ids.dtype == torch.bool:
            ids = ids.nonzero().squeeze(-1)
        return ids.long().reshape(-1)

    def _check_world(self, world: int) -> None:
        if not 0 <= world < self.num_worlds:
            raise ValueError(f"world={world}: allowed 0..{self.num_worlds - 1}")
