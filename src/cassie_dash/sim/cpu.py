"""CPU backend: N persistent MuJoCo worlds stepped in C threads by `mujoco.batch.Batch`.

One `step(substeps)` is one C call for all worlds and all substeps (the PD lives in the model's
actuators), so no Python runs per substep or per world. State fields are zero-copy numpy views
of the batch's rows; reads convert them to float32 torch tensors in one copy each.

Divergence: MuJoCo resets a world whose state blows up to the model's default pose, upright and
finite, and goes on stepping it; only its warning counters (``warning[:, i, 1]``; column 0 is the
offending DOF) and its clock, set back to 0, tell. A world whose counters rose, whose clock ran
short of the substeps it was stepped (a reset after a divergence the counters no longer show:
MuJoCo's reset clears them before counting the new one), whose step raised, or whose state is
non-finite is flagged `diverged` in the returned `SimState`. The caller resets it; the other
worlds are unaffected.
"""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np
import torch

from cassie_dash.model.constants import MOTOR_NAMES, PASSIVE_NAMES
from cassie_dash.model.kinematics import pd_gains, write_pd_gains
from cassie_dash.model.mjcf import ModelConfig, load_model
from cassie_dash.sim.backend import SimState
from cassie_dash.sim.randomize import check_delay, check_names

SPRING_JOINTS = ("left-shin", "left-heel-spring", "right-shin", "right-heel-spring")


class CpuSim:
    """`SimBackend` on `mujoco.batch.Batch` (threads release the GIL)."""

    def __init__(self, num_worlds: int, nthread: int = 2, model_cfg: ModelConfig | None = None):
        if num_worlds < 1:
            raise ValueError(f"num_worlds={num_worlds}: need at least 1")
        if nthread < 1:
            raise ValueError(f"nthread={nthread}: need at least 1")
        self.model_cfg = model_cfg or ModelConfig()
        self.model = load_model(self.model_cfg)
        self.num_worlds = num_worlds
        self.device = torch.device("cpu")
        self.physics_dt = float(self.model.opt.timestep)
        self.batch = mujoco.batch.Batch(self.model, num_worlds, nthread, persistent=True)
        self._qpos = self.batch.bind("qpos")
        self._qvel = self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        self._time = self.batch.bind("time")
        self._act_force = self.batch.bind("actuator_force")
        self._sensordata = self.batch.bind("sensordata")
        m = self.model
        self.actuator_gear = torch.tensor(m.actuator_gear[:, 0], dtype=torch.float32)
        self.sensor_slices = {
            m.sensor(i).name: slice(int(m.sensor_adr[i]), int(m.sensor_adr[i] + m.sensor_dim[i]))
            for i in range(m.nsensor)
        }
        self._spring_dofs = [m.joint(n).dofadr[0] for n in SPRING_JOINTS]
        self._motor_jnt = [m.joint(n).id for n in MOTOR_NAMES]
        self._passive_jnt = [m.joint(n).id for n in PASSIVE_NAMES]
        self._nominal = {
            "geom_friction": m.geom_friction.copy(),
            "body_mass": m.body_mass.copy(),
            "body_inertia": m.body_inertia.copy(),
            "body_ipos": m.body_ipos.copy(),
            "dof_damping": m.dof_damping.copy(),
            "jnt_stiffness": m.jnt_stiffness.copy(),
            "geom_solref": m.geom_solref.copy(),
        }
        self._kp0, self._kd0 = pd_gains(m)
        self._history_basis = _history_basis(m) if m.nhistory > 0 else None
        self._history = self.batch.bind("history") if m.nhistory > 0 else None
        self._warn_total = self._warnings().copy()
        self._failed = np.zeros(num_worlds, dtype=bool)

    # --- state -----------------------------------------------------------------------------
    def reset(
        self, ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor, targets: torch.Tensor
    ) -> None:
        idx = _np_ids(ids)
        if idx.size == 0:
            return
        self.batch.reset(idx, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self._qpos[idx] = qpos.detach().cpu().double().numpy()
        self._qvel[idx] = qvel.detach().cpu().double().numpy()
        self._ctrl[idx] = targets.detach().cpu().double().numpy()
        if self._history_basis is not None:  # delay buffers start full of the reset targets
            t0, basis = self._history_basis
            self._history[idx] = t0[None] + self._ctrl[idx] @ basis
        self.batch.forward(idx)
        self._warn_total[idx] = self._warnings()[idx]
        self._failed[idx] = False

    def set_targets(self, targets: torch.Tensor) -> None:
        self._ctrl[:] = targets.detach().cpu().double().numpy()

    def step(self, substeps: int) -> SimState:
        if substeps < 1:
            raise ValueError(f"substeps={substeps}: need at least 1")
        self._failed[:] = False
        due = self._time + (substeps - 0.5) * self.physics_dt  # the clock, less half a substep
        try:
            self.batch.step(nstep=substeps, stage=mujoco.mjtStage.mjSTAGE_VEL)
        except mujoco.batch.SimulationError as err:  # the other worlds ran to completion
            self._failed[np.asarray(err.ids)] = True
        self._failed |= self._time < due  # MuJoCo reset the world on the way
        warn = self._warnings()  # kept in _failed, so every read of this state says so
        self._failed |= warn != self._warn_total
        self._warn_total[:] = warn
        return self.read()

    def _warnings(self) -> np.ndarray:
        """(N,) MuJoCo warnings counted per world (all kinds)."""
        return self.batch.warning[:, :, 1].sum(axis=1)

    def push(self, ids: torch.Tensor, dv: torch.Tensor) -> None:
        idx = _np_ids(ids)
        if idx.size:
            self._qvel[idx, 0:3] += dv.detach().cpu().double().numpy()

    def read(self) -> SimState:
        qpos = torch.from_numpy(self._qpos.astype(np.float32))
        qvel = torch.from_numpy(self._qvel.astype(np.float32))
        sd = torch.from_numpy(self._sensordata.astype(np.float32))
        finite = torch.isfinite(qpos).all(1) & torch.isfinite(qvel).all(1)
        finite &= torch.isfinite(sd).all(1)
        diverged = torch.from_numpy(self._failed.copy()) | ~finite
        return SimState(
            qpos=qpos,
            qvel=qvel,
            sensors={k: sd[:, s] for k, s in self.sensor_slices.items()},
            motor_torque=torch.from_numpy(self._act_force.astype(np.float32)) * self.actuator_gear,
            time=torch.from_numpy(self._time.astype(np.float32)),
            diverged=diverged,
        )

    # --- dynamics randomization ------------------------------------------------------------
    def randomize(self, ids: torch.Tensor, params: dict[str, torch.Tensor]) -> None:
        """Write per-world model fields for worlds `ids` from nominal values and `params`."""
        check_names(params)
        idx = _np_ids(ids)
        if idx.size == 0:
            return
        p = {k: v.detach().cpu().double().numpy() for k, v in params.items()}
        nom = self._nominal
        b = self.batch
        if "friction_scale" in p:
            f = b.expand("geom_friction")
            f[idx] = nom["geom_friction"][None] * np.array([1.0, 1.0, 1.0])
            f[idx, :, 0] *= p["friction_scale"][:, None]
        if "contact_stiffness_scale" in p:
            s = b.expand("geom_solref")
            s[idx] = nom["geom_solref"][None]
            s[idx, :, 0] *= p["contact_stiffness_scale"][:, None]
        if "damping_scale" in p:
            b.expand("dof_damping")[idx] = nom["dof_damping"][None] * p["damping_scale"]
        if "spring_scale" in p:
            k = b.expand("jnt_stiffness")
            k[idx] = nom["jnt_stiffness"][None]
            jids = [self.model.joint(n).id for n in SPRING_JOINTS]
            k[np.ix_(idx, jids)] = nom["jnt_stiffness"][jids][None] * p["spring_scale"]
        if any(n in p for n in ("kp_scale", "kd_scale", "torque_efficiency")):
            # efficiency scales the PD output (kp and kd together); the torque limits stay
            ones = np.ones((idx.size, 10))
            eff = p.get("torque_efficiency", ones)
            kp = self._kp0[None] * p.get("kp_scale", ones) * eff
            kd = self._kd0[None] * p.get("kd_scale", ones) * eff
            gain = b.expand("actuator_gainprm")
            bias = b.expand("actuator_biasprm")
            g, bi = gain[idx].copy(), bias[idx].copy()
            write_pd_gains(self.model.actuator_gaintype, g, bi, kp, kd)
            gain[idx], bias[idx] = g, bi
        if "delay_s" in p:
            check_delay(p["delay_s"], self.model.actuator_history[:, 0].min() * self.physics_dt)
            b.expand("actuator_delay")[idx] = p["delay_s"][:, None]
        if "mass_scale" in p or "com_offset" in p:
            ms = p.get("mass_scale", np.ones((idx.size, self.model.nbody)))
            b.expand("body_mass")[idx] = nom["body_mass"][None] * ms
            b.expand("body_inertia")[idx] = nom["body_inertia"][None] * ms[..., None]
            ipos = b.expand("body_ipos")
            ipos[idx] = nom["body_ipos"][None] + p.get("com_offset", 0.0)
            b.set_const(idx)

    def model_of(self, world: int) -> mujoco.MjModel:
        """A copy of world `world`'s (randomized) model, e.g. for rendering."""
        return self.batch.get_model(world)

    def data_of(self, world: int) -> mujoco.MjData:
        """World `world`'s full MjData (derived fields from its last call)."""
        return self.batch.get_data(world)


def _history_basis(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """The delay-buffer contents at time 0 as an affine map of the 10 PD targets.

    mj_initCtrlHistory fills an MjData's buffers for one ctrl vector; the contents are affine in
    it, so `t0 + ctrl @ basis` fills many worlds' buffers at once at reset."""
    from cassie_dash.model.kinematics import init_ctrl_history

    def fill(ctrl: np.ndarray) -> np.ndarray:
        d = mujoco.MjData(m)
        init_ctrl_history(m, d, ctrl)
        return d.history.copy()

    t0 = fill(np.zeros(m.nu))
    basis = np.stack([fill(np.eye(m.nu)[i]) - t0 for i in range(m.nu)])
    return t0, basis


def _np_ids(ids: torch.Tensor | np.ndarray | None) -> np.ndarray:
    if ids is None:
        raise ValueError("ids must be given (use torch.arange(N) for all worlds)")
    if isinstance(ids, torch.Tensor):
        ids = ids.detach().cpu()
        if ids.dtype == torch.bool:
            ids = ids.nonzero().squeeze(-1)
        return ids.numpy().astype(np.int64)
    return np.asarray(ids, dtype=np.int64)
