"""``Simulation``: HOAP-2 in MuJoCo, driven one command period at a time.

Each ``step`` takes (25,) joint targets in the canonical order, runs the physics for one command
period in batched ``mj_step`` calls (no Python between physics steps) and returns the sensor
frame read at its end. Given
the same seed and inputs, a simulation produces the same frames bit for bit (MuJoCo is
deterministic on one thread; the optional sensor noise comes from a seeded generator).

Given a ``sim.gap.RobotGap``, the simulation is the physical robot's stand-in: the perturbed
model, the command delay, and frames that carry only what the HOAP-2 reports (no base pose);
the simulator's exact state stays available apart, in ``ground_truth``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import asdict, dataclass

import mujoco
import numpy as np
from tqdm import tqdm

from hoap2_description.configuration import (
    LOWER_LIMITS,
    UPPER_LIMITS,
    to_mujoco_qpos,
)
from hoap2_description.exceptions import InvalidConfigurationError
from hoap2_description.fileio import software_versions
from hoap2_description.joints import JOINT_NAMES
from hoap2_description.models import ROOT_LINK
from hoap2_description.poses import base_pose_on_floor, home_pose
from hoap2_description.sensors import FOOT_SENSOR_NAMES, SensorFrame, SensorLog
from hoap2_description.walk import FALL_HEIGHT, FALL_TILT, trunk_down
from sim.exceptions import InvalidCommandError, SimulationParameterError
from sim.gap import RobotGap
from sim.model import (
    ACCEL_SENSOR,
    BASE_POSITION_SENSOR,
    BASE_QUATERNION_SENSOR,
    DEFAULT_GAINS,
    FRICTION,
    GYRO_SENSOR,
    JOINT_SENSOR_PREFIX,
    ServoGains,
    build_model,
)
from sim.noise import NO_NOISE, SensorNoise

_ENDS = np.cumsum([len(JOINT_NAMES), 3, 3, len(FOOT_SENSOR_NAMES), 7])
FRAME_SLICES = tuple(slice(start, end) for start, end in zip((0, *_ENDS[:-1]), _ENDS,
                                                             strict=True))
"""Where q, gyro, accel, foot forces and base pose lie in a gathered frame (plain slices: the
command loop reads a frame every period, and np.split costs 5 % of a step)."""
SENSORS_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


def advance(model: mujoco.MjModel, data: mujoco.MjData, nstep: int) -> None:
    """``nstep`` physics steps, evaluating the sensors only in the last one (the only one read):
    the sensors' acceleration stage costs about 14 % of a step."""
    if nstep > 1:
        model.opt.disableflags |= SENSORS_OFF
        try:
            mujoco.mj_step(model, data, nstep=nstep - 1)
        finally:
            model.opt.disableflags &= ~SENSORS_OFF
    mujoco.mj_step(model, data)


def checked_joint_vector(q: np.ndarray, what: str) -> np.ndarray:
    """``q`` as a (25,) float array; ``InvalidCommandError`` naming ``what`` if it is not one or
    not finite."""
    q = np.asarray(q, dtype=float)
    if q.shape != (len(JOINT_NAMES),):
        raise InvalidCommandError(
            f"{what} has shape {q.shape}, expected ({len(JOINT_NAMES)},) rad, canonical order")
    if not np.all(np.isfinite(q)):
        i = int(np.flatnonzero(~np.isfinite(q))[0])
        raise InvalidCommandError(f"{what}: joint '{JOINT_NAMES[i]}' is {q[i]}")
    return q


@dataclass(frozen=True)
class GroundTruth:
    """The simulator's exact state at the end of a period, which a physical robot would not
    report: for evaluation, never for the planner.

    frame: the readings without noise and with the trunk's ``base_pose``.
    dq: (25,) joint velocities, rad/s, canonical order.
    """

    frame: SensorFrame
    dq: np.ndarray


class Simulation:
    """HOAP-2 standing on a flat floor in MuJoCo.

    command_period: s between two ``step`` calls (one command); a whole number of physics steps.
    physics_dt: MuJoCo timestep, s.
    seed: seeds the sensor noise (the physics itself has no randomness).
    gains: servo gains and joint dynamics (``ServoGains``).
    friction: sliding friction between the soles (and the body) and the floor.
    noise: sensor noise (``sim.noise.SensorNoise``); none by default.
    gap: a ``sim.gap.RobotGap``: build that perturbed robot, delay the commands by its
        ``delay_periods``, and report no base pose (NaN) in the frames. ``gains`` and
        ``friction`` are then the nominal values the perturbation applies to; they, not the
        perturbed ones, are what ``metadata`` records.
    """

    joint_names: tuple[str, ...] = JOINT_NAMES

    def __init__(self, command_period: float = 0.01, physics_dt: float = 0.001, seed: int = 0,
                 gains: ServoGains = DEFAULT_GAINS, friction: float = FRICTION,
                 noise: SensorNoise = NO_NOISE, gap: RobotGap | None = None) -> None:
        steps = command_period / physics_dt if physics_dt > 0 else np.nan
        if not (np.isfinite(steps) and steps >= 1 and abs(steps - round(steps)) < 1e-9):
            raise SimulationParameterError(
                f"command_period {command_period} s is not a whole number (>= 1) of "
                f"physics_dt {physics_dt} s")
        self.command_period = float(command_period)
        self.physics_dt = float(physics_dt)
        self.steps_per_command = round(steps)
        self.seed = seed
        self.gains = gains
        self.friction = friction
        self.noise = noise
        self._gap = gap
        self.model = build_model(gains, physics_dt, friction, gap)
        self.data = mujoco.MjData(self.model)
        self._trunk = self.model.body(ROOT_LINK).id
        self._joint_dofs = np.array([self.model.joint(n).dofadr[0] for n in JOINT_NAMES])
        quaternion = self._sensor_indices([BASE_QUATERNION_SENSOR])
        # One gather of sensordata gives a frame: q (25), gyro, accel, feet (8), base xyz + xyzw.
        self._frame_index = np.concatenate([
            self._sensor_indices([JOINT_SENSOR_PREFIX + n for n in JOINT_NAMES]),
            self._sensor_indices([GYRO_SENSOR, ACCEL_SENSOR, *FOOT_SENSOR_NAMES,
                                  BASE_POSITION_SENSOR]),
            quaternion[[1, 2, 3, 0]],  # MuJoCo's w-first -> x, y, z, w
        ])
        self.reset()

    def _sensor_indices(self, names) -> np.ndarray:
        """Indices in ``sensordata`` of the named sensors' values, in the order of ``names``."""
        sensors = [self.model.sensor(name) for name in names]
        return np.concatenate([np.arange(s.adr[0], s.adr[0] + s.dim[0]) for s in sensors])

    @property
    def time(self) -> float:
        """Simulated time since the last ``reset``, s."""
        return float(self.data.time)

    @property
    def fallen(self) -> bool:
        """True once a frame since the last ``reset`` was a fall (``hoap2_description.walk``'s
        ``trunk_down``; it stays true: a robot that fell and bounced still fell)."""
        return self._fallen

    @property
    def metadata(self) -> dict:
        """Parameters of this simulation, for the logs it produces."""
        return {
            "backend": "mujoco", "command_period": self.command_period,
            "physics_dt": self.physics_dt, "seed": self.seed, "gains": self.gains.as_dict(),
            "friction": self.friction, "noise": asdict(self.noise),
            "fall_height": FALL_HEIGHT, "fall_tilt": float(FALL_TILT),
            "software": software_versions(),
        }

    def reset(self, q: np.ndarray | None = None, base: np.ndarray | None = None,
              settle: float = 0.0) -> SensorFrame:
        """Start again at rest at joints ``q`` ((25,) rad, canonical order; home pose when
        omitted) with the trunk at ``base`` ((7,) x, y, z m; qx, qy, qz, qw; when omitted, the
        pose that puts both soles flat on the floor). Returns the frame at time 0.

        settle: s of physics holding ``q`` before the clock starts, so the robot begins in its
        loaded equilibrium (servos sagged under its weight, contacts compressed) instead of
        dropping into it; the settling steps are not logged and ``time`` restarts at 0."""
        q = home_pose() if q is None else checked_joint_vector(q, "reset q")
        if not (np.isfinite(settle) and settle >= 0):
            raise SimulationParameterError(f"reset settle is {settle}, expected seconds >= 0")
        outside = np.flatnonzero((q < LOWER_LIMITS - 1e-9) | (q > UPPER_LIMITS + 1e-9))
        if len(outside):
            i = outside[0]
            raise InvalidCommandError(
                f"reset q: joint '{JOINT_NAMES[i]}' is {q[i]:.4f} rad, outside its limits "
                f"[{LOWER_LIMITS[i]:.4f}, {UPPER_LIMITS[i]:.4f}]")
        if base is None:
            base = base_pose_on_floor(q)
        try:
            qpos = to_mujoco_qpos(self.model, q, base)
        except InvalidConfigurationError as exc:
            raise InvalidCommandError(f"reset base: {exc}") from None
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = qpos
        self.data.act[:] = q  # the servo setpoints start where the joints are
        mujoco.mj_forward(self.model, self.data)
        if settle > 0:
            mujoco.mj_step(self.model, self.data, nstep=round(settle / self.physics_dt))
            self.data.time = 0.0
        self._noise = self.noise.start(np.random.default_rng(self.seed))
        # The servos hold the starting pose until the first delayed command arrives.
        self._pending = deque([q.copy()] * (0 if self._gap is None else self._gap.delay_periods))
        self._push = np.zeros(3)
        self._push_steps = 0
        self._fallen = False
        self._frame = self._read_sensors()
        return self._frame

    def step(self, q_target: np.ndarray) -> SensorFrame:
        """Command (25,) joint targets, rad, canonical order, and advance one command period.

        Targets are clamped to the joint limits; each servo's setpoint ramps from where it was to
        its target over the period, no faster than the joint's speed limit (5 rad/s)."""
        target = np.minimum(np.maximum(checked_joint_vector(q_target, "q_target"), LOWER_LIMITS),
                            UPPER_LIMITS)
        if self._pending:
            self._pending.append(target)
            target = self._pending.popleft()
        # ctrl beyond the speed limit is clamped by the servo's ctrlrange.
        self.data.ctrl[:] = (target - self.data.act) / self.command_period
        remaining = self.steps_per_command
        if self._push_steps:
            pushed = min(self._push_steps, remaining)
            self.data.xfrc_applied[self._trunk, :3] = self._push
            advance(self.model, self.data, pushed)
            self.data.xfrc_applied[self._trunk, :3] = 0.0
            self._push_steps -= pushed
            remaining -= pushed
        if remaining:
            advance(self.model, self.data, remaining)
        self._frame = self._read_sensors()
        self._fallen = self._fallen or trunk_down(self._exact[FRAME_SLICES[4]])
        return self._frame

    def read(self) -> SensorFrame:
        """The frame read at the end of the last ``step`` (or at the ``reset``)."""
        return self._frame

    def ground_truth(self) -> GroundTruth:
        """The exact state behind ``read()``'s frame (``dq`` is taken at the period's end,
        1 ms after the readings)."""
        q, gyro, accel, forces, base = (self._exact[part].copy() for part in FRAME_SLICES)
        return GroundTruth(SensorFrame(time=self._frame.time, q=q, gyro=gyro, accel=accel,
                                       foot_forces=forces, base_pose=base),
                           self.data.qvel[self._joint_dofs].copy())

    def apply_push(self, force: np.ndarray, duration: float) -> None:
        """Push the trunk at its centre of mass with ``force`` ((3,) N, world frame) for
        ``duration`` s, from the next ``step`` on (rounded to whole physics steps)."""
        force = np.asarray(force, dtype=float)
        if force.shape != (3,) or not np.all(np.isfinite(force)):
            raise InvalidCommandError(f"push force {force!r}: expected 3 finite numbers, N")
        if not (np.isfinite(duration) and duration >= 0):
            raise InvalidCommandError(f"push duration {duration}: expected seconds >= 0")
        self._push = force
        self._push_steps = round(duration / self.physics_dt)

    def run(self, q_targets: np.ndarray, metadata: dict | None = None,
            progress: bool = False) -> SensorLog:
        """``step`` through (T, 25) targets, one per command period, and return their log
        (``q_cmd`` = the targets as given)."""
        q_targets = np.asarray(q_targets, dtype=float)
        if q_targets.ndim != 2 or q_targets.shape[1] != len(JOINT_NAMES):
            raise InvalidCommandError(
                f"q_targets has shape {q_targets.shape}, expected (T, {len(JOINT_NAMES)})")
        frames = [self.step(q) for q in tqdm(q_targets, disable=not progress, unit="cmd",
                                             desc="simulating")]
        return SensorLog.from_frames(JOINT_NAMES, q_targets, frames,
                                     {**self.metadata, "fallen": self.fallen, **(metadata or {})})

    def _read_sensors(self) -> SensorFrame:
        """The frame from ``sensordata``, which ``mj_step`` computes at the start of its last
        physics step: the readings lag the period's end by one physics step (1 ms)."""
        self._exact = values = self.data.sensordata[self._frame_index]
        q, gyro, accel, forces, base = (values[part] for part in FRAME_SLICES)
        gyro, accel, forces = self._noise.apply(gyro, accel, forces)
        if self._gap is not None:
            base = np.full(7, np.nan)  # the HOAP-2 has no sensor for it
        return SensorFrame(time=self.time, q=q, gyro=gyro,
                           accel=accel, foot_forces=forces, base_pose=base)
