"""The physical HOAP-2: what its control PC must provide, and the conversion to SI units.

The vendor's interface speaks encoder ticks: 209 ticks per degree (the HOAP-2 motion files, [W]
controller in ``../shared/reference/hoap2.md``), with a sign per joint because some servos count
against the joint's positive direction. ``EncoderScale`` converts, ``VendorAdapter`` turns a
``VendorInterface`` into the ``RobotAdapter`` the bridge drives.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from math import pi

import numpy as np

from hoap2_description.joints import JOINT_NAMES
from hoap2_description.sensors import SensorFrame
from hw.adapter import RobotAdapter
from hw.exceptions import AdapterError

TICKS_PER_DEGREE = 209.0
INT32 = (-(2**31), 2**31 - 1)

# Tick signs of Webots' HOAP-2 controller (its ``pulse`` table, +-209 per joint), in the canonical
# order. [W] counts the waist about -y where hoap2_description uses +y, hence the flip there.
# [W] does not drive the neck and the hands (pulse 0): +1 there is unverified. Check every sign
# on the robot (move one joint by hand, watch the reading) before the first powered run.
HOAP2_SIGNS: dict[str, int] = {
    "right_hip_yaw": 1, "right_hip_roll": 1, "right_hip_pitch": -1, "right_knee": 1,
    "right_ankle_pitch": 1, "right_ankle_roll": -1,
    "left_hip_yaw": 1, "left_hip_roll": 1, "left_hip_pitch": 1, "left_knee": -1,
    "left_ankle_pitch": -1, "left_ankle_roll": -1,
    "right_shoulder_pitch": 1, "right_shoulder_roll": 1, "right_arm_yaw": -1, "right_elbow": -1,
    "left_shoulder_pitch": -1, "left_shoulder_roll": 1, "left_arm_yaw": -1, "left_elbow": 1,
    "waist_pitch": -1, "head_yaw": 1, "head_pitch": 1, "right_gripper": 1, "left_gripper": 1,
}


@dataclass(frozen=True)
class EncoderScale:
    """ticks = sign * ticks_per_degree * degrees(q) + offset, per joint.

    signs: (J,) +1 or -1.   offsets: (J,) ticks read at q = 0.   ticks_per_degree: > 0.
    """

    signs: np.ndarray
    offsets: np.ndarray
    ticks_per_degree: float = TICKS_PER_DEGREE

    def __post_init__(self):
        signs = np.asarray(self.signs, dtype=float)
        offsets = np.asarray(self.offsets, dtype=float)
        if signs.ndim != 1 or not np.all(np.isin(signs, (-1.0, 1.0))):
            raise AdapterError(f"EncoderScale.signs: expected a vector of +1/-1, got {signs}")
        if offsets.shape != signs.shape or not np.all(np.isfinite(offsets)):
            raise AdapterError(f"EncoderScale.offsets: expected {len(signs)} finite tick counts")
        if not self.ticks_per_degree > 0:
            raise AdapterError(f"EncoderScale.ticks_per_degree: expected > 0, got "
                               f"{self.ticks_per_degree}")
        object.__setattr__(self, "signs", signs)
        object.__setattr__(self, "offsets", offsets)

    @classmethod
    def hoap2(cls, offsets=None) -> EncoderScale:
        """The HOAP-2's scale in canonical joint order (``HOAP2_SIGNS``, 209 ticks/degree)."""
        signs = np.array([HOAP2_SIGNS[name] for name in JOINT_NAMES], dtype=float)
        return cls(signs, np.zeros(len(signs)) if offsets is None else offsets)

    @property
    def ticks_per_radian(self) -> np.ndarray:
        """(J,) signed ticks per radian."""
        return self.signs * self.ticks_per_degree * 180.0 / pi

    def to_ticks(self, q: np.ndarray) -> np.ndarray:
        """(J,) rad → (J,) int64 ticks, rounded to the nearest tick."""
        ticks = np.rint(np.asarray(q, dtype=float) * self.ticks_per_radian + self.offsets)
        if ticks.shape != self.signs.shape or not np.all(np.isfinite(ticks)) \
                or np.any(ticks < INT32[0]) or np.any(ticks > INT32[1]):
            raise AdapterError(f"to_ticks: {q} does not give {len(self.signs)} int32 tick counts")
        return ticks.astype(np.int64)

    def to_radians(self, ticks: np.ndarray) -> np.ndarray:
        """(J,) ticks → (J,) rad."""
        ticks = np.asarray(ticks, dtype=float)
        if ticks.shape != self.signs.shape:
            raise AdapterError(f"to_radians: expected {len(self.signs)} tick counts, "
                               f"got shape {ticks.shape}")
        return (ticks - self.offsets) / self.ticks_per_radian


class VendorInterface(ABC):
    """What the HOAP-2 control PC's code must implement (arrays in canonical joint order).

    Every call returns at once except ``wait_servo_tick``, which paces the loop: the bridge calls
    it once per 1 ms servo tick, after ``write_servo_targets``.
    """

    @abstractmethod
    def open(self) -> None:
        """Power and enable the servos, holding their current positions."""

    @abstractmethod
    def close(self) -> None:
        """Leave the servos holding their last targets."""

    @abstractmethod
    def read_encoders(self) -> np.ndarray:
        """(25,) integer encoder ticks."""

    @abstractmethod
    def read_gyro(self) -> np.ndarray:
        """(3,) torso angular velocity, rad/s (convert from the sensor's raw units here)."""

    @abstractmethod
    def read_accelerometer(self) -> np.ndarray:
        """(3,) torso specific force, m/s² (+z up when still)."""

    @abstractmethod
    def read_foot_forces(self) -> np.ndarray:
        """(8,) sole forces, N, in ``hoap2_description.sensors.FOOT_SENSOR_NAMES`` order."""

    @abstractmethod
    def write_servo_targets(self, ticks: np.ndarray) -> None:
        """(25,) int64 servo targets, ticks, applied from the next servo tick on."""

    @abstractmethod
    def wait_servo_tick(self) -> float:
        """Block until the next servo tick; return the robot's clock, s."""


class VendorAdapter(RobotAdapter):
    """A ``RobotAdapter`` for the physical HOAP-2, converting between ticks and radians.

    safe_pose: (25,) rad the watchdog ramps to; default: the pose measured at ``open``
    (the robot was started in a pose its operator chose as safe).
    """

    joint_names = JOINT_NAMES
    servo_period = 0.001
    lockstep = False

    def __init__(self, vendor: VendorInterface, scale: EncoderScale | None = None,
                 safe_pose: np.ndarray | None = None):
        self.vendor = vendor
        self.scale = scale if scale is not None else EncoderScale.hoap2()
        if len(self.scale.signs) != len(self.joint_names):
            raise AdapterError(f"VendorAdapter: the encoder scale has {len(self.scale.signs)} "
                               f"joints, expected {len(self.joint_names)}")
        self._safe_pose = None if safe_pose is None else np.asarray(safe_pose, dtype=float)
        self._time = 0.0

    @property
    def safe_pose(self) -> np.ndarray:
        return self._safe_pose

    def open(self) -> None:
        self.vendor.open()
        if self._safe_pose is None:
            self._safe_pose = self.limits.clip(self.read().q)

    def close(self) -> None:
        self.vendor.close()

    def read(self) -> SensorFrame:
        return SensorFrame(
            time=self._time,
            q=self.scale.to_radians(self.vendor.read_encoders()),
            gyro=np.asarray(self.vendor.read_gyro(), dtype=float),
            accel=np.asarray(self.vendor.read_accelerometer(), dtype=float),
            foot_forces=np.asarray(self.vendor.read_foot_forces(), dtype=float),
        )

    def write(self, q_target: np.ndarray) -> None:
        self.vendor.write_servo_targets(self.scale.to_ticks(q_target))

    def step(self) -> None:
        self._time = self.vendor.wait_servo_tick()
