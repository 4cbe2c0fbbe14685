"""HOAP-2's MuJoCo model: the description's URDF plus what physics needs.

One source of truth: ``hoap2_description.models.load_mujoco_spec`` loads the URDF (with its free
joint ``root`` on ``trunk``); this module adds the floor, one servo per joint, joint damping and
rotor inertia, the sole contact pads, the sensors and the solver options. See sim/README.md for
why each number is what it is.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from hoap2_description.joints import JOINTS
from hoap2_description.models import ROOT_LINK, load_mujoco_spec
from hoap2_description.poses import SOLE_FRAMES
from hoap2_description.sensors import FOOT_SENSOR_NAMES, FOOT_SENSOR_POSITIONS
from sim.exceptions import ModelBuildError, SimulationParameterError

if TYPE_CHECKING:
    from sim.gap import RobotGap

FRICTION = 1.0
"""Sliding friction of the soles on the floor (rubber on a hard floor, ``measured-notes``)."""

IMU_FRAME = "imu"
"""The description's gyroscope frame, at the centre of the torso (thesis), axes as ``torso``."""

# The sole touches the floor through its four force sensors
# (hoap2_description.sensors.FOOT_SENSOR_POSITIONS, HOAP-3's 83 x 47 mm rectangle): one small
# sphere per sensor (one contact each, which keeps the physics fast; a box costs 4 contacts a
# pad, 3x the time). So the support polygon is the sensors' rectangle, inside the 94 x 62 mm
# plate.
PAD_RADIUS = 0.004  # m

# Collision filtering: the floor collides with every body geom and nothing else does, so the
# robot stands on its pads and falls on its body, but its links never collide with each other.
FLOOR_BITS = (1, 1)  # contype, conaffinity
BODY_BITS = (1, 0)

JOINT_SENSOR_PREFIX = "q_"
GYRO_SENSOR = "imu_gyro"
ACCEL_SENSOR = "imu_accel"
BASE_POSITION_SENSOR = "trunk_position"
BASE_QUATERNION_SENSOR = "trunk_quaternion"


@dataclass(frozen=True)
class ServoGains:
    """The position servo on every joint, and the joint's own passive dynamics.

    kp: stiffness, N·m/rad.   kv: servo damping, N·m·s/rad.
    armature: reflected rotor inertia added to each joint, kg·m².
    damping: passive viscous friction of the gear train, N·m·s/rad.

    Defaults: kp 300 / kv 3, a stiff servo, so that the gyro (the planner's learning signal)
    shows the whole body's motion rather than servo compliance; a much softer one (kp 50 /
    kv 1) cannot hold the robot on one foot. ``bench/reference_gait.py`` compares the default
    with kp 100 / kv 2 on the reference walk. With armature 0.02 ([V6]'s 0.0187, rounded) the
    servo's natural frequency is at most sqrt(kp / armature) = 122 rad/s and its damping ratio
    at most kv / (2 sqrt(kp armature)) = 0.61 (the links' inertia adds to the armature); 9 N·m
    saturates at 1.7° of error, a stiff geared servo.
    """

    kp: float = 300.0
    kv: float = 3.0
    armature: float = 0.02
    damping: float = 0.05

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (np.isfinite(value) and value >= 0):
                raise SimulationParameterError(
                    f"ServoGains.{name} is {value}, expected a finite number >= 0")
        if self.kp <= 0:
            raise SimulationParameterError("ServoGains.kp must be positive")

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


DEFAULT_GAINS = ServoGains()


def build_spec(gains: ServoGains = DEFAULT_GAINS, physics_dt: float = 0.001,
               friction: float = FRICTION, gap: RobotGap | None = None) -> mujoco.MjSpec:
    """The full simulation spec; ``compile()`` it, or extend it first (e.g. a viewer's lights).

    gap: a ``sim.gap.RobotGap`` to build the perturbed robot: its links' masses and centres of
    mass, ``friction`` and ``gains`` scaled by its factors (its command delay is the
    ``Simulation``'s)."""
    if gap is not None:
        gains = gap.servo_gains(gains)
        friction = friction * gap.friction_scale
    if not (np.isfinite(physics_dt) and physics_dt > 0):
        raise SimulationParameterError(
            f"physics_dt is {physics_dt}, expected a positive number of seconds")
    if not (np.isfinite(friction) and friction > 0):
        raise SimulationParameterError(f"friction is {friction}, expected a positive number")
    spec = load_mujoco_spec(floating_base=True)
    if gap is not None:
        gap.perturb_links(spec)
    spec.option.timestep = physics_dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    _filter_collisions(spec)
    _add_floor(spec, friction)
    for side, frame in SOLE_FRAMES.items():
        _add_sole_pads(spec, side, _body(spec, frame), friction)
    _add_servos(spec, gains)
    _add_sensors(spec)
    return spec


def build_model(gains: ServoGains = DEFAULT_GAINS, physics_dt: float = 0.001,
                friction: float = FRICTION, gap: RobotGap | None = None) -> mujoco.MjModel:
    """Compiled ``build_spec``."""
    return build_spec(gains, physics_dt, friction, gap).compile()


def pad_name(sensor: str) -> str:
    """Collision pad carrying the foot sensor ``sensor`` (a ``FOOT_SENSOR_NAMES`` entry)."""
    return f"{sensor}_pad"


def _body(spec: mujoco.MjSpec, name: str) -> mujoco.MjsBody:
    body = spec.body(name)
    if body is None:
        raise ModelBuildError(f"the HOAP-2 description has no link '{name}'")
    return body


def _friction(sliding: float) -> list[float]:
    """Sliding, torsional (m) and rolling (m) friction, MuJoCo's defaults beside ``sliding``."""
    return [sliding, 0.005, 0.0001]


def _add_floor(spec: mujoco.MjSpec, friction: float) -> None:
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
        friction=_friction(friction), contype=FLOOR_BITS[0], conaffinity=FLOOR_BITS[1],
        rgba=[0.55, 0.6, 0.65, 1],
    )


def _filter_collisions(spec: mujoco.MjSpec) -> None:
    """Body geoms touch only the floor; the feet's own boxes are replaced by the sensor pads."""
    feet = set()
    for frame in SOLE_FRAMES.values():
        foot = _body(spec, frame).parent
        feet.add(foot.name)
        feet.update(b.name for b in foot.find_all(mujoco.mjtObj.mjOBJ_BODY))
    for geom in spec.geoms:
        if geom.contype == 0 and geom.conaffinity == 0:
            continue  # visual
        if geom.parent.name in feet:
            geom.contype, geom.conaffinity = 0, 0
        else:
            geom.contype, geom.conaffinity = BODY_BITS


def _add_sole_pads(spec: mujoco.MjSpec, side: str, sole: mujoco.MjsBody,
                   friction: float) -> None:
    """Four massless contact spheres under the sole, each inside a touch sensor's site."""
    for sensor, (x, y) in zip(FOOT_SENSOR_NAMES, FOOT_SENSOR_POSITIONS, strict=True):
        if not sensor.startswith(f"{side}_"):
            continue
        centre = [x, y, PAD_RADIUS]
        sole.add_geom(
            name=pad_name(sensor), type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=centre,
            size=[PAD_RADIUS, 0, 0], density=0, friction=_friction(friction),
            contype=BODY_BITS[0], conaffinity=BODY_BITS[1], group=3, rgba=[0.9, 0.3, 0.1, 1],
        )
        # The site is larger than its pad so the contact point (inside the penetration) falls in.
        sole.add_site(name=sensor, type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre,
                      size=[PAD_RADIUS + 0.001, PAD_RADIUS + 0.001, PAD_RADIUS + 0.004],
                      group=4)


def _add_servos(spec: mujoco.MjSpec, gains: ServoGains) -> None:
    """One servo per joint, canonical order, so ``ctrl`` and ``act`` index like JOINT_NAMES.

    The servo is an integrated-velocity position servo: its setpoint (the actuator's activation)
    moves towards the commanded target at ``ctrl`` rad/s, bounded by the joint's speed limit and
    clamped to its range. The command layer sets ``ctrl`` so the setpoint ramps to the target over
    one command period, like the host PC interpolating HOAP-2's 10 ms commands at 1 kHz.
    """
    for joint in JOINTS:
        mj_joint = spec.joint(joint.name)
        if mj_joint is None:
            raise ModelBuildError(f"the HOAP-2 description has no joint '{joint.name}'")
        mj_joint.armature = gains.armature
        mj_joint.damping = [gains.damping, 0.0, 0.0]
        servo = spec.add_actuator(name=joint.name, target=joint.name,
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT)
        servo.set_to_intvelocity(kp=gains.kp, kv=gains.kv)
        servo.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        servo.ctrlrange = [-joint.velocity, joint.velocity]
        servo.actlimited = mujoco.mjtLimited.mjLIMITED_TRUE
        servo.actrange = [joint.lower, joint.upper]
        servo.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        servo.forcerange = [-joint.effort, joint.effort]


def _add_sensors(spec: mujoco.MjSpec) -> None:
    """Joint encoders, the imu's gyro and accelerometer, the 8 sole sensors, the trunk pose."""
    for joint in JOINTS:
        spec.add_sensor(name=JOINT_SENSOR_PREFIX + joint.name,
                        type=mujoco.mjtSensor.mjSENS_JOINTPOS,
                        objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=joint.name)
    imu = _body(spec, IMU_FRAME).add_site(name=IMU_FRAME, size=[0.005, 0, 0], group=4)
    for name, kind in ((GYRO_SENSOR, mujoco.mjtSensor.mjSENS_GYRO),
                       (ACCEL_SENSOR, mujoco.mjtSensor.mjSENS_ACCELEROMETER)):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=imu.name)
    for sensor in FOOT_SENSOR_NAMES:
        spec.add_sensor(name=sensor, type=mujoco.mjtSensor.mjSENS_TOUCH,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=sensor)
    for name, kind in ((BASE_POSITION_SENSOR, mujoco.mjtSensor.mjSENS_FRAMEPOS),
                       (BASE_QUATERNION_SENSOR, mujoco.mjtSensor.mjSENS_FRAMEQUAT)):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_XBODY,
                        objname=ROOT_LINK)
