"""The host-side safety layer: a ``Robot`` in front of any backend that passes only safe commands.

Rules, applied to every ``command`` in this order:

1. Emergency stop: while latched every command raises ``EmergencyStopError``; the backend holds
   the measured pose taken when the stop was pressed, until ``clear_emergency_stop``.
2. Validity: a target that is not a (J,) vector raises ``CommandShapeError``; one holding NaN or
   inf raises ``NonFiniteCommandError`` (both ``UnsafeCommandError``). Nothing is forwarded.
3. Position: each joint is clamped into [lower, upper].
4. Speed: each joint moves at most ``velocity * command_period`` from the previous safe target
   (the first command starts from the measured pose, clipped into range).

Watchdog: a period that ends (``sync``) without a new command holds the last safe target, which is
sent again so that the backend never coasts on stale motion. After ``watchdog_periods`` such
periods in a row the watchdog counts as tripped (``watchdog_tripped``, counter
``watchdog_trips``); the robot keeps holding, and the next command continues from the held target
under the speed rule, so it never jumps. This layer sees only the caller's periods: a backend that
runs on its own clock (the bridge) has its own wall-clock watchdog.

Every rule that changes or refuses a command increments one of ``counters``.
"""

from __future__ import annotations

import numpy as np

from hoap2_description.sensors import SensorFrame
from hw.exceptions import CommandShapeError, EmergencyStopError, NonFiniteCommandError
from hw.limits import JointLimits
from hw.robot import Robot

COUNTERS = (
    "commands",            # calls to command()
    "forwarded",           # targets passed to the backend: safe commands and holds
    "position_clamps",     # commands changed by the position rule
    "velocity_clamps",     # commands changed by the speed rule
    "rejected_shape",      # refused: not a (J,) vector
    "rejected_nonfinite",  # refused: NaN or inf
    "rejected_estop",      # refused: emergency stop latched
    "watchdog_holds",      # periods that ended without a command (last safe target held)
    "watchdog_trips",      # times ``watchdog_periods`` such periods came in a row
    "emergency_stops",     # emergency_stop() calls that latched
)


class SafeRobot:
    """A ``Robot`` that wraps ``backend`` and applies the rules of this module.

    backend: any ``Robot``. If it has ``emergency_stop()`` / ``clear_emergency_stop()`` (the
        bridge backend does) they are called too, so the robot side latches as well.
    limits: defaults to the backend's own; pass tighter ones to restrict a run further.
    watchdog_periods: consecutive command-less periods after which the watchdog trips (>= 1).
    """

    def __init__(self, backend: Robot, limits: JointLimits | None = None,
                 watchdog_periods: int = 5):
        if watchdog_periods < 1:
            raise ValueError(f"watchdog_periods: expected >= 1, got {watchdog_periods}")
        self.backend = backend
        self.limits = limits if limits is not None else backend.limits
        if self.limits.joint_names != tuple(backend.joint_names):
            raise ValueError("SafeRobot: limits.joint_names differ from the backend's joint_names")
        self.watchdog_periods = watchdog_periods
        self.counters = dict.fromkeys(COUNTERS, 0)
        self._last_safe: np.ndarray | None = None
        self._commanded = False
        self._missed = 0
        self._estopped = False

    # The Robot protocol's attributes; ``limits`` are the ones actually enforced.
    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.limits.joint_names

    @property
    def command_period(self) -> float:
        return self.backend.command_period

    @property
    def estopped(self) -> bool:
        """True while the emergency stop is latched."""
        return self._estopped

    @property
    def watchdog_tripped(self) -> bool:
        """True while ``watchdog_periods`` or more periods in a row ended without a command."""
        return self._missed >= self.watchdog_periods

    @property
    def last_safe_command(self) -> np.ndarray | None:
        """(J,) rad: the last target forwarded to the backend (None before the first)."""
        return None if self._last_safe is None else self._last_safe.copy()

    def command(self, q_target) -> None:
        self.counters["commands"] += 1
        if self._estopped:
            self.counters["rejected_estop"] += 1
            raise EmergencyStopError("emergency stop latched: call clear_emergency_stop() first")
        try:
            q = self.limits.validate(q_target)
        except CommandShapeError:
            self.counters["rejected_shape"] += 1
            raise
        except NonFiniteCommandError:
            self.counters["rejected_nonfinite"] += 1
            raise
        previous = self._last_safe if self._last_safe is not None else self._measured_pose()
        result = self.limits.limit(q, previous, self.command_period)
        self.counters["position_clamps"] += result.position_clamped
        self.counters["velocity_clamps"] += result.velocity_clamped
        self._forward(result.q)
        self._commanded = True

    def sync(self) -> None:
        if self._commanded:
            self._missed = 0
        elif not self._estopped and self._last_safe is not None:
            self._missed += 1
            self.counters["watchdog_holds"] += 1
            self.counters["watchdog_trips"] += self._missed == self.watchdog_periods
            self._forward(self._last_safe)
        self._commanded = False
        self.backend.sync()

    def read(self) -> SensorFrame:
        return self.backend.read()

    def emergency_stop(self) -> None:
        """Latch the stop: hold the measured pose, refuse every command until cleared."""
        if self._estopped:
            return
        self.counters["emergency_stops"] += 1
        hold = self._measured_pose()
        self._forward(hold)
        self._estopped = True
        self._missed = 0
        if hasattr(self.backend, "emergency_stop"):
            self.backend.emergency_stop()

    def clear_emergency_stop(self) -> None:
        """Release the stop; motion resumes from the held pose under the speed rule."""
        if hasattr(self.backend, "clear_emergency_stop"):
            self.backend.clear_emergency_stop()
        self._estopped = False

    def close(self) -> None:
        self.backend.close()

    def __enter__(self) -> SafeRobot:
        self.backend.__enter__()
        return self

    def __exit__(self, *exc_info) -> None:
        self.backend.__exit__(*exc_info)

    def _measured_pose(self) -> np.ndarray:
        q = np.asarray(self.backend.read().q, dtype=float)
        # An encoder glitch must not become a target: keep the last safe value for such joints.
        fallback = self._last_safe if self._last_safe is not None else self.limits.clip(
            np.zeros(len(self.joint_names)))
        return self.limits.clip(np.where(np.isfinite(q), q, fallback))

    def _forward(self, q: np.ndarray) -> None:
        self.backend.command(q.copy())
        self._last_safe = q
        self.counters["forwarded"] += 1
