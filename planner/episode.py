"""``Episode``: one recorded run as the predictors learn from it, a state and an action sequence.

Alignment: ``actions[t]`` is the command chosen after observing ``states[t]``, and
``states[t + 1]`` is its consequence (the reading at the end of the period it was applied in).
The last action therefore has no recorded consequence and is not used for fitting.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hoap2_description.sensors import FOOT_SENSOR_NAMES, SensorLog
from planner.exceptions import InvalidEpisodeError

SENSOR_COLUMNS: dict[str, tuple[str, ...]] = {
    "gyro": ("gyro_x", "gyro_y", "gyro_z"),
    "accel": ("accel_x", "accel_y", "accel_z"),
    "foot_forces": FOOT_SENSOR_NAMES,
}


@dataclass
class Episode:
    """states: (T, S) sensor readings (gyro rad/s first, then any other sensors in their SI units).
    actions: (T, n) embedding coordinates [φ rad in [0, 2π), r, h1 … h_{n-2}] of the commands.
    state_names: S names of the state columns (``SENSOR_COLUMNS`` names for logged sensors).
    """

    states: np.ndarray
    actions: np.ndarray
    state_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.states = np.asarray(self.states, dtype=float)
        self.actions = np.asarray(self.actions, dtype=float)
        if self.states.ndim != 2 or self.actions.ndim != 2:
            raise InvalidEpisodeError(
                f"states and actions must be 2-D (T, S) and (T, A); got shapes "
                f"{self.states.shape} and {self.actions.shape}")
        if len(self.states) != len(self.actions):
            raise InvalidEpisodeError(
                f"states has {len(self.states)} rows but actions has {len(self.actions)}; "
                "expected one action per state")
        for field in ("states", "actions"):
            values = getattr(self, field)
            if not np.all(np.isfinite(values)):
                row = int(np.argwhere(~np.isfinite(values))[0, 0])
                raise InvalidEpisodeError(f"{field} is not finite at row {row}")
        if not self.state_names:
            names = SENSOR_COLUMNS["gyro"] if self.states.shape[1] == 3 else ()
            self.state_names = names or tuple(f"state_{i}" for i in range(self.states.shape[1]))
        self.state_names = tuple(self.state_names)
        if len(self.state_names) != self.states.shape[1]:
            raise InvalidEpisodeError(
                f"state_names has {len(self.state_names)} names for {self.states.shape[1]} "
                "state columns")

    def __len__(self) -> int:
        return len(self.states)

    @classmethod
    def from_sensor_log(cls, log: SensorLog, coords: np.ndarray,
                        sensors: Sequence[str] = ("gyro",)) -> Episode:
        """Pair a log with the (T, n) embedding coordinates of its T commands.

        ``log.gyro[k]`` is read after command k, so the state seen when command k+1 was chosen is
        reading k: states = readings[:-1], actions = coords[1:] (T−1 rows).
        """
        coords = np.asarray(coords, dtype=float)
        if coords.ndim != 2 or len(coords) != len(log):
            raise InvalidEpisodeError(
                f"coords has shape {coords.shape}, expected ({len(log)}, n): one row per "
                "logged command")
        unknown = [s for s in sensors if s not in SENSOR_COLUMNS]
        if unknown or "gyro" not in sensors[:1]:
            raise InvalidEpisodeError(
                f"sensors {tuple(sensors)}: expected 'gyro' first, then any of "
                f"{tuple(SENSOR_COLUMNS)}")
        readings = np.hstack([getattr(log, s) for s in sensors])
        names = tuple(name for s in sensors for name in SENSOR_COLUMNS[s])
        return cls(readings[:-1], coords[1:], names)


def as_episodes(episodes: Sequence[Episode | tuple[np.ndarray, np.ndarray]]) -> list[Episode]:
    """Accept ``Episode`` objects or (states, actions) pairs; check they agree in width."""
    out = [e if isinstance(e, Episode) else Episode(*e) for e in episodes]
    if not out:
        raise InvalidEpisodeError("no episodes given")
    first = out[0]
    for i, e in enumerate(out[1:], start=1):
        if (e.states.shape[1], e.actions.shape[1]) != (first.states.shape[1],
                                                        first.actions.shape[1]):
            raise InvalidEpisodeError(
                f"episode {i} has state/action widths {e.states.shape[1]}/{e.actions.shape[1]}, "
                f"episode 0 has {first.states.shape[1]}/{first.actions.shape[1]}")
        if e.state_names != first.state_names:
            raise InvalidEpisodeError(f"episode {i} state_names differ from episode 0's")
    return out
