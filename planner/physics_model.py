"""``PhysicsModel``: the physics predictor's own MuJoCo HOAP-2, its identifiable parameters, the
state estimated from what the robot reports, and batched rollouts of commanded targets.

The model is the nominal one (``sim.model.build_spec``), built once and kept apart from any
robot's simulation. ``coarse`` makes it cheaper where its predictions stay accurate
(``bench/predictor.py`` measures both): a coarser timestep, the body's collision boxes switched
off (a standing or walking robot touches the floor only with its sole pads; a fall is predicted
by the gyro either way), and fewer solver iterations.

``PhysicsParameters`` are what identification (``planner.identification``) fits, a subset of
what ``sim.gap.RobotGap`` perturbs: the floor friction, one servo-stiffness and one
servo-damping factor, one mass factor over every link (the gap's per-link masses are not
identifiable from a gyro and eight foot forces; their mean is), the command delay, and where
the whole body's centre of mass lies off the model's (the sum of the gap's per-link offsets and
masses; it decides how the walk pitches and rolls, and standing still it is over the centre of
pressure). Applying parameters changes a copy's arrays in place, so
a batch of candidates is a list of models of one size signature, which ``mujoco.rollout``
accepts.

The state (``estimate_state``) uses only a robot's report (``SensorLog``: encoders, gyro,
accelerometer, foot forces, the commands sent): joint angles from the encoders, their rates by
finite differences; the torso's roll and pitch by a complementary filter of the gyro (less its
bias, measured over the run's opening stance) and the accelerometer's gravity direction, the
heading set to 0 (the floor is flat and the same everywhere, so the readings do not depend on
it); then the trunk's tilt and height near that which put the loaded pads into the floor by
their depth under their load at the parameters' friction (MuJoCo's contacts are soft: at
friction 1, 0.3 mm at 1 N, 1.6 mm at 50 N; ``pad_depths``), and
its velocity by holding the loaded pads still. The servo setpoints follow from the commands
sent, replayed through the servo's setpoint ramp (``setpoint_ramp``) with the delay.
"""

from __future__ import annotations

import copy
import os
from dataclasses import asdict, dataclass, replace

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from hoap2_description.configuration import LOWER_LIMITS, UPPER_LIMITS, VELOCITY_LIMITS
from hoap2_description.joints import JOINT_NAMES
from hoap2_description.models import ROOT_LINK
from hoap2_description.sensors import FOOT_SENSOR_NAMES, SensorLog
from planner.exceptions import ShapeError
from sim.model import (
    DEFAULT_GAINS,
    FRICTION,
    GYRO_SENSOR,
    IMU_FRAME,
    JOINT_SENSOR_PREFIX,
    PAD_RADIUS,
    ServoGains,
    build_spec,
    pad_name,
)

COARSE_PHYSICS_DT = 0.005
"""s: the coarse model's timestep (the robot's is 0.001 s); ``bench/predictor.py`` measures its
gyro against the fine model's over a recorded run."""
READING_LAG = 0.001
"""s: ``sim.Simulation``'s readings are its sensors at the start of the period's last 1 ms
physics step; the model reads its own at the step start nearest that instant."""
COARSE_SOLVER_ITERATIONS = 20
"""Constraint-solver iterations of the coarse model (MuJoCo's default 100): contacts on eight
pads converge in a few with the warm start."""
ATTITUDE_TIME_CONSTANT = 2.0
"""s: the complementary filter trusts the integrated gyro over shorter times, the
accelerometer's gravity direction over longer ones (walking accelerations average out); the
loaded pads then correct the tilt. 2 s gave a trunk tilt error of 0.62° mean on sim-gap:0
against 0.78° at 0.5 s (docs/experiments/2026-12-17-physics-predictor.md)."""
PAD_LOAD = 0.5
"""N: a pad reading more is on the floor (an unloaded pad reads 0, noise being relative)."""
ATTITUDE_PRIOR = np.radians(2.0)
"""rad: how far the fitted trunk tilt may stray from the IMU's, against the loaded pads'
heights (``PAD_HEIGHT_TOLERANCE``); with three loaded pads or more the pads decide."""
PAD_HEIGHT_TOLERANCE = 0.0005
"""m: the loaded pads' bottoms lie at their depth (``pad_depths``) within this."""
PAD_DEPTH_BY_FRICTION = np.array([
    # friction, m of depth at 0 N, m per N
    [0.3, 0.026e-3, 0.0025e-3],
    [0.5, 0.048e-3, 0.0074e-3],
    [0.6, 0.074e-3, 0.0099e-3],
    [0.7, 0.102e-3, 0.0126e-3],
    [0.8, 0.137e-3, 0.0157e-3],
    [0.9, 0.162e-3, 0.0206e-3],
    [1.0, 0.186e-3, 0.0276e-3],
    [1.2, 0.196e-3, 0.0481e-3],
    [1.5, 0.112e-3, 0.1157e-3],
])
"""A loaded pad's bottom sinks into the floor by a depth at 0 N plus a compliance per N it
carries (MuJoCo's soft contact, whose pyramidal friction cone makes it softer as the friction
grows): least-squares lines through the nominal 1 ms model's pads over the bench's walks at each
floor friction (at 1.0: 0.28 mm at 1 N, 1.57 mm at 50 N, 0.23 mm residual; a 1 mm difference
under pads 50 mm apart is a 1.1° tilt). ``pad_depths`` interpolates between the rows."""
STANCE_LEAST_ROWS = 10
"""Rows of opening stance (``stance_rows``) the gyro's bias and the centre-of-mass offset need;
the runner's hold gives 50."""
SUPPORT_SHARE = 0.2
"""A sole whose force total carries at least this share of both is on the floor."""
STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
CTRL = mujoco.mjtState.mjSTATE_CTRL


@dataclass(frozen=True)
class PhysicsParameters:
    """The model's identified physics.

    friction: floor (and pad) sliding friction coefficient.
    stiffness_scale, damping_scale: factors on every servo's kp and kv.
    mass_scale: factor on every link's mass and inertia.
    delay_periods: command periods between a command and its reaching the servos.
    com_offset_x, com_offset_y: m, the whole body's centre of mass moved in the trunk's frame
    (forward, left), carried by the trunk link (``PhysicsModel.with_parameters``).
    """

    friction: float = FRICTION
    stiffness_scale: float = 1.0
    damping_scale: float = 1.0
    mass_scale: float = 1.0
    delay_periods: int = 0
    com_offset_x: float = 0.0
    com_offset_y: float = 0.0

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @property
    def continuous(self) -> np.ndarray:
        """(4,) friction, stiffness, damping and mass factors: the least-squares unknowns."""
        return np.array([self.friction, self.stiffness_scale, self.damping_scale,
                         self.mass_scale])

    def with_continuous(self, values: np.ndarray) -> PhysicsParameters:
        friction, stiffness, damping, mass = (float(v) for v in values)
        return replace(self, friction=friction, stiffness_scale=stiffness,
                       damping_scale=damping, mass_scale=mass)


@dataclass(frozen=True)
class EstimatedState:
    """The model's state at the end of a log row, from the robot's report alone.

    qpos: (nq,) MuJoCo positions (trunk at heading 0 over the origin).  qvel: (nv,).
    act: (25,) servo setpoints, rad.  pending: (d, 25) commands sent but not yet at the servos
    (d = the delay), oldest first, rad.  support: (2,) left, right sole on the floor."""

    qpos: np.ndarray
    qvel: np.ndarray
    act: np.ndarray
    pending: np.ndarray
    support: np.ndarray


class PhysicsModel:
    """The HOAP-2 model the physics predictor rolls forward.

    gains: the nominal servo gains the parameters scale (the robot's ``LearningConfig`` kp,
    kv).  command_period: s per command.  coarse: the fast model (module docstring), else the
    robot's own (1 ms).  threads: ``mujoco.rollout`` threads (default: the CPUs available).
    """

    def __init__(self, gains: ServoGains = DEFAULT_GAINS, command_period: float = 0.01,
                 coarse: bool = True, parameters: PhysicsParameters | None = None,
                 threads: int | None = None) -> None:
        physics_dt = COARSE_PHYSICS_DT if coarse else 0.001
        steps = command_period / physics_dt
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            physics_dt, steps = command_period, 1.0
        self.gains = gains
        self.command_period = float(command_period)
        self.physics_dt = float(physics_dt)
        self.steps_per_command = round(steps)
        self.coarse = coarse
        # the physics step whose start a period's reading is taken at: the robot reads its
        # sensors one of its own steps (1 ms) before the period's end
        self._reading_step = round((self.command_period - READING_LAG) / self.physics_dt)
        spec = build_spec(gains, physics_dt, FRICTION)
        if coarse:
            pads = {pad_name(s) for s in FOOT_SENSOR_NAMES}
            for geom in spec.geoms:
                if geom.name not in pads and geom.name != "floor":
                    geom.contype, geom.conaffinity = 0, 0
            spec.option.iterations = COARSE_SOLVER_ITERATIONS
        self.nominal = spec.compile()
        self.threads = max(1, threads or len(os.sched_getaffinity(0)))
        self._scratch = mujoco.MjData(self.nominal)
        self._rollout_data = [mujoco.MjData(self.nominal) for _ in range(self.threads)]
        self._friction_geoms = np.array(
            [self.nominal.geom("floor").id] + [self.nominal.geom(pad_name(s)).id
                                              for s in FOOT_SENSOR_NAMES])
        self._gyro = self._sensor_slice(GYRO_SENSOR)
        self._encoders = np.array([self._sensor_slice(JOINT_SENSOR_PREFIX + n).start
                                   for n in JOINT_NAMES])
        self.last_encoders = np.zeros((0, 0, len(JOINT_NAMES)))
        self.last_trunk_xy = np.zeros((0, 0, 2))
        # the trunk's x, y in a rollout's state: qpos[0:2], which follows the time
        after_time = mujoco.mj_stateSize(self.nominal, mujoco.mjtState.mjSTATE_TIME)
        self._trunk_xy = slice(after_time, after_time + 2)
        self._feet = np.concatenate([np.arange(*self._sensor_slice(s).indices(10**6)[:2])
                                     for s in FOOT_SENSOR_NAMES])
        self._joint_qpos = np.array([self.nominal.joint(n).qposadr[0] for n in JOINT_NAMES])
        # (25,) the joints' indices in qvel, canonical order
        self.joint_dofs = np.array([self.nominal.joint(n).dofadr[0] for n in JOINT_NAMES])
        self._trunk = self.nominal.body(ROOT_LINK).id
        self._imu = self.nominal.site(IMU_FRAME).id
        self._pads = np.array([self.nominal.geom(pad_name(s)).id for s in FOOT_SENSOR_NAMES])
        self._attitudes: dict[int, tuple[SensorLog, np.ndarray, np.ndarray]] = {}
        self.parameters = parameters or PhysicsParameters()
        self.model = self.with_parameters(self.parameters)

    def _sensor_slice(self, name: str) -> slice:
        sensor = self.nominal.sensor(name)
        return slice(int(sensor.adr[0]), int(sensor.adr[0] + sensor.dim[0]))

    # ---------------------------------------------------------------- parameters
    def with_parameters(self, parameters: PhysicsParameters) -> mujoco.MjModel:
        """A copy of the nominal model with ``parameters`` (its delay is the rollouts')."""
        model = copy.copy(self.nominal)
        model.geom_friction[self._friction_geoms, 0] = parameters.friction
        kp = self.gains.kp * parameters.stiffness_scale
        kv = self.gains.kv * parameters.damping_scale
        model.actuator_gainprm[:, 0] = kp
        model.actuator_biasprm[:, 1] = -kp
        model.actuator_biasprm[:, 2] = -kv
        model.body_mass[:] = self.nominal.body_mass * parameters.mass_scale
        model.body_inertia[:] = self.nominal.body_inertia * parameters.mass_scale
        model.body_subtreemass[:] = self.nominal.body_subtreemass * parameters.mass_scale
        # the whole body's centre of mass moves by the offset when the trunk's alone moves by
        # the offset times the body's mass over the trunk's (a scale of every mass cancels)
        lever = self.nominal.body_subtreemass[self._trunk] / self.nominal.body_mass[self._trunk]
        model.body_ipos[self._trunk] = self.nominal.body_ipos[self._trunk] + lever * np.array(
            [parameters.com_offset_x, parameters.com_offset_y, 0.0])
        return model

    def set_parameters(self, parameters: PhysicsParameters) -> None:
        self.parameters = parameters
        self.model = self.with_parameters(parameters)

    # ---------------------------------------------------------------- servos
    def setpoint_ramp(self, applied: np.ndarray, act: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
        """The servos' control through (T, 25) targets as they reach the servos (rad), from
        setpoints ``act`` (25,) rad: (T, 25) ctrl, rad/s, held over each period (what
        ``sim.Simulation.step`` sets), and (T, 25) the setpoints at each period's end."""
        applied = np.clip(np.asarray(applied, dtype=float), LOWER_LIMITS, UPPER_LIMITS)
        ctrl = np.empty_like(applied)
        ends = np.empty_like(applied)
        for k, target in enumerate(applied):
            ctrl[k] = (target - act) / self.command_period
            act = np.clip(act + np.clip(ctrl[k], -VELOCITY_LIMITS, VELOCITY_LIMITS)
                          * self.command_period, LOWER_LIMITS, UPPER_LIMITS)
            ends[k] = act
        return ctrl, ends

    def delayed(self, pending: np.ndarray, commands: np.ndarray) -> np.ndarray:
        """(T, 25) targets reaching the servos when (T, 25) ``commands`` follow the (d, 25)
        ``pending`` ones (a delay of d periods)."""
        return np.vstack([pending, commands])[:len(commands)]

    # ---------------------------------------------------------------- state
    def estimate_state(self, log: SensorLog, row: int, delay_periods: int | None = None
                       ) -> EstimatedState:
        """The state at the end of ``log``'s row ``row`` (module docstring); the delay
        (default: the parameters') says which commands are still pending."""
        delay = self.parameters.delay_periods if delay_periods is None else delay_periods
        if not 0 <= row < len(log):
            raise ShapeError(f"row {row} is outside the log's {len(log)} rows")
        period = log.command_period
        q = log.q[row]
        previous = log.q[max(row - 1, 0)]
        before = log.q[max(row - 2, 0)]
        dq = (3 * q - 4 * previous + before) / (2 * period) if row >= 2 else (
            (q - previous) / period)
        data, model = self._scratch, self.nominal
        mujoco.mj_resetData(model, data)
        data.qpos[3] = 1.0
        data.qpos[self._joint_qpos] = q
        mujoco.mj_kinematics(model, data)
        imu_in_trunk = data.site_xmat[self._imu].reshape(3, 3)
        pads_in_trunk = data.geom_xpos[self._pads].copy()  # (8, 3) m, trunk at the origin
        imu_tilt = self.torso_attitude(log, row) * Rotation.from_matrix(imu_in_trunk).inv()
        loaded = log.foot_forces[row] > PAD_LOAD
        if not loaded.any():
            loaded[:] = True
        depths = pad_depths(log.foot_forces[row][loaded], self.parameters.friction)
        tilt, height = _grounded_attitude(imu_tilt, pads_in_trunk[loaded], depths)
        trunk = Rotation.from_rotvec([tilt[0], tilt[1], 0.0])
        data.qpos[3:7] = trunk.as_quat(scalar_first=True)
        data.qpos[2] = height
        data.qvel[:] = 0.0
        data.qvel[self.joint_dofs] = dq
        # the gyro is the torso's rate; the trunk's is that less the joints between them
        data.qvel[3:6] = imu_in_trunk @ (log.gyro[row] - self.gyro_bias(log))
        mujoco.mj_forward(model, data)
        waist = data.cvel[self._imu_body()][:3] - data.cvel[self._trunk][:3]
        data.qvel[3:6] -= trunk.inv().apply(waist)
        mujoco.mj_forward(model, data)
        # the loaded pads stand still: the trunk moves the opposite of their mean velocity
        jacobian = np.zeros((3, model.nv))
        velocities = []
        for pad in self._pads[loaded]:
            mujoco.mj_jacGeom(model, data, jacobian, None, pad)
            velocities.append(jacobian @ data.qvel)
        data.qvel[:3] -= np.mean(velocities, axis=0)
        totals = log.foot_force_totals[row]
        support = totals >= SUPPORT_SHARE * max(totals.sum(), 1e-9)
        sent = log.q_cmd[:row + 1]
        applied = np.vstack([np.tile(sent[0], (delay, 1)), sent])[:row + 1]
        _, ends = self.setpoint_ramp(applied, sent[0].copy())
        pending = sent[len(sent) - delay:] if delay else np.zeros((0, len(JOINT_NAMES)))
        return EstimatedState(data.qpos.copy(), data.qvel.copy(), ends[-1].copy(),
                              np.array(pending), support)

    def centre_of_pressure_offset(self, log: SensorLog, row: int) -> np.ndarray:
        """(2,) m, the robot's centre of pressure (its loaded pads' centres weighted by their
        forces) less the nominal model's centre of mass over the floor, in the trunk's frame
        (forward, left), at ``row``'s estimated posture; standing still, the two coincide on the
        robot, so this is where its centre of mass lies off the model's."""
        state = self.estimate_state(log, row)
        data, model = self._scratch, self.nominal
        mujoco.mj_resetData(model, data)
        data.qpos[:] = state.qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        forces = log.foot_forces[row]
        pressure = forces @ data.geom_xpos[self._pads] / max(forces.sum(), 1e-9)
        shift = pressure[:2] - data.subtree_com[self._trunk][:2]
        # the floor-plane shift of an offset in the trunk's x, y is the trunk rotation's top-left
        # block times it
        rotation = data.xmat[self._trunk].reshape(3, 3)
        return np.linalg.solve(rotation[:2, :2], shift)

    def _imu_body(self) -> int:
        return int(self.nominal.site_bodyid[self._imu])

    def torso_attitude(self, log: SensorLog, row: int) -> Rotation:
        """The torso's attitude at ``row``, heading arbitrary (``torso_attitudes``, from the
        gyro less its ``gyro_bias``)."""
        return Rotation.from_quat(self._log_estimates(log)[0][row])

    def gyro_bias(self, log: SensorLog) -> np.ndarray:
        """(3,) rad/s, the gyro's bias in ``log``: its mean over the opening stance
        (``stance_rows``, the robot standing still), 0 when there are fewer than
        ``STANCE_LEAST_ROWS``. A prediction of the gyro's readings adds it back."""
        return self._log_estimates(log)[1]

    def _log_estimates(self, log: SensorLog) -> tuple[np.ndarray, np.ndarray]:
        """(T, 4) torso attitudes and (3,) the gyro's bias: one pass over the log, kept for
        its later rows (the last 8 logs)."""
        cached = self._attitudes.get(id(log))
        if cached is None or cached[0] is not log:
            rows = stance_rows(log)
            bias = (log.gyro[rows].mean(axis=0) if len(rows) >= STANCE_LEAST_ROWS
                    else np.zeros(3))
            cached = (log, torso_attitudes(log, bias), bias)
            self._attitudes = {id(log): cached, **dict(list(self._attitudes.items())[:7])}
        return cached[1], cached[2]

    def initial_state(self, state: EstimatedState, model: mujoco.MjModel | None = None
                      ) -> np.ndarray:
        """(nstate,) ``mujoco.rollout``'s full physics state of ``state``."""
        model = model or self.model
        data = self._scratch
        mujoco.mj_resetData(model, data)
        data.qpos[:], data.qvel[:], data.act[:] = state.qpos, state.qvel, state.act
        out = np.empty(mujoco.mj_stateSize(model, STATE))
        mujoco.mj_getState(model, data, out, STATE)
        return out

    # ---------------------------------------------------------------- rollouts
    def rollout(self, initial_states: np.ndarray, controls: np.ndarray,
                models: list[mujoco.MjModel] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Roll K initial states ((K, nstate)) forward under (K, T, 25) per-period ctrl, on
        ``threads`` threads; ``models``: one per rollout (default: this model for all).
        Returns the (K, T, 3) gyro rad/s and the (K, T, 8) foot forces N read in each period
        where ``sim.Simulation`` reads them (``READING_LAG`` before its end, to the nearest
        physics step); ``last_encoders``: the (K, T, 25) joint angles, rad, and
        ``last_trunk_xy``: the (K, T, 2) trunk position x, y in the model's world, m, alike."""
        controls = np.asarray(controls, dtype=float)
        if controls.ndim != 3 or controls.shape[2] != len(JOINT_NAMES):
            raise ShapeError(f"controls has shape {controls.shape}, expected (K, T, 25)")
        n = self.steps_per_command
        # one more step, so that the last period's reading (at its end) is computed
        per_step = np.concatenate([np.repeat(controls, n, axis=1), controls[:, -1:]], axis=1)
        count = len(initial_states)
        chosen = models if models is not None else [self.model] * count
        states, sensordata = mj_rollout.rollout(
            chosen, self._rollout_data, np.asarray(initial_states), per_step,
            control_spec=CTRL, initial_warmstart=np.zeros((count, self.nominal.nv)))
        frames = sensordata[:, self._reading_step::n][:, :controls.shape[1]]
        self.last_encoders = frames[..., self._encoders]
        self.last_trunk_xy = states[:, self._reading_step::n][:, :controls.shape[1],
                                                              self._trunk_xy]
        return frames[..., self._gyro], frames[..., self._feet]

    def replay(self, log: SensorLog, start: int, commands: np.ndarray,
               parameters: list[PhysicsParameters] | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """The model's readings after each of (T, 25) ``commands`` sent after ``log``'s row
        ``start``, from the state estimated there, for each of ``parameters`` (default: the
        model's own): (P, T, 3) gyro and (P, T, 8) foot forces."""
        parameters = parameters or [self.parameters]
        states, controls, models = [], [], []
        for candidate in parameters:
            model = self.with_parameters(candidate)
            state = self.estimate_state(log, start, candidate.delay_periods)
            ctrl, _ = self.setpoint_ramp(self.delayed(state.pending, commands), state.act)
            states.append(self.initial_state(state, model))
            controls.append(ctrl)
            models.append(model)
        gyro, feet = self.rollout(np.array(states), np.array(controls), models)
        return gyro + self.gyro_bias(log), feet


def pad_depths(forces: np.ndarray, friction: float) -> np.ndarray:
    """(P,) m, how deep pads carrying (P,) ``forces`` (N) sink into a floor of ``friction``
    (``PAD_DEPTH_BY_FRICTION``, interpolated, its end rows beyond it)."""
    table = PAD_DEPTH_BY_FRICTION
    depth = np.interp(friction, table[:, 0], table[:, 1])
    compliance = np.interp(friction, table[:, 0], table[:, 2])
    return depth + compliance * np.asarray(forces, dtype=float)


def centre_of_mass_in_trunk(model: mujoco.MjModel, joint_angles: np.ndarray) -> np.ndarray:
    """(3,) m, the whole body's centre of mass in the trunk's frame with the (25,) joint angles
    (rad, canonical order), for any build of the HOAP-2 model (``sim.model.build_spec``)."""
    data = mujoco.MjData(model)
    data.qpos[3] = 1.0
    for name, angle in zip(JOINT_NAMES, joint_angles, strict=True):
        data.qpos[model.joint(name).qposadr[0]] = angle
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    return data.subtree_com[model.body(ROOT_LINK).id].copy()


def _grounded_attitude(imu_tilt: Rotation, pads: np.ndarray, depths: np.ndarray
                       ) -> tuple[np.ndarray, float]:
    """(2,) trunk roll and pitch rotation-vector components, rad, and its height, m: the tilt
    near the IMU's that puts the (P, 3) loaded pads (centres in the trunk's frame) their (P,)
    ``depths`` (m) into the floor, by least squares over tilt and height."""
    heading = imu_tilt.as_euler("ZYX")[0]
    prior = (Rotation.from_euler("z", -heading) * imu_tilt).as_rotvec()[:2]

    def residuals(x: np.ndarray) -> np.ndarray:
        rotation = Rotation.from_rotvec([x[0], x[1], 0.0])
        bottoms = rotation.apply(pads)[:, 2] + x[2] - PAD_RADIUS + depths
        return np.concatenate([bottoms / PAD_HEIGHT_TOLERANCE, (x[:2] - prior) / ATTITUDE_PRIOR])

    start = np.array([*prior, PAD_RADIUS - Rotation.from_rotvec([*prior, 0.0]).apply(pads)[:, 2]
                      .min()])
    fit = least_squares(residuals, start, method="lm")
    return fit.x[:2], float(fit.x[2])


def stance_rows(log: SensorLog) -> np.ndarray:
    """(R,) the rows of ``log``'s opening stance, with every pad loaded: the rows its
    metadata's ``stance`` (first, stop) names (``planner.runner.RunTargets.stance``: the
    robot commanded to stand still), else those before the first command that differs from
    the first row's."""
    if "stance" in log.metadata:
        first, stop = log.metadata["stance"]
        rows = np.arange(int(first), min(int(stop), len(log)))
    else:
        changed = np.flatnonzero(np.any(log.q_cmd != log.q_cmd[0], axis=1))
        rows = np.arange(changed[0] if len(changed) else len(log))
    return rows[np.all(log.foot_forces[rows] > PAD_LOAD, axis=1)]


def torso_attitudes(log: SensorLog, gyro_bias: np.ndarray | None = None) -> np.ndarray:
    """(T, 4) the torso's attitude at each row (x, y, z, w quaternions, heading arbitrary): the
    gyro (less the (3,) ``gyro_bias``, rad/s) integrated from the first row's accelerometer
    tilt, pulled toward each row's gravity direction (the accelerometer's) with
    ``ATTITUDE_TIME_CONSTANT``."""
    period = log.command_period
    gain = period / ATTITUDE_TIME_CONSTANT
    up = log.accel / np.maximum(np.linalg.norm(log.accel, axis=1, keepdims=True), 1e-9)
    bias = np.zeros(3) if gyro_bias is None else np.asarray(gyro_bias, dtype=float)
    steps = Rotation.from_rotvec((log.gyro - bias) * period)
    attitude = _level_from(up[0])
    out = np.empty((len(log), 4))
    out[0] = attitude.as_quat()
    for k in range(1, len(log)):
        attitude = attitude * steps[k]
        expected = attitude.inv().apply([0.0, 0.0, 1.0])
        # turn the body so that its estimated "up" moves toward the measured one
        attitude = attitude * Rotation.from_rotvec(gain * np.cross(up[k], expected))
        out[k] = attitude.as_quat()
    return out


def _level_from(up: np.ndarray) -> Rotation:
    """The attitude whose "up", in the body frame, is the (3,) unit vector ``up``."""
    rotation, _ = Rotation.align_vectors([up], [[0.0, 0.0, 1.0]])
    return rotation.inv()

