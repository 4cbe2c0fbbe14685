"""``RobotGap``: how a simulated HOAP-2 differs from the model the planner knows.

The physical robot's stand-in (issue 14, item 1): each link's mass and centre of mass, the floor
friction, the servos' stiffness and damping and a command delay are drawn once from a seed and
stay fixed for a whole learning run. The draw has a ``numpy.random.default_rng(seed)`` stream of
its own; the sensor noise (``sim.noise``) and everything else use other streams.

The perturbations are for evaluation only: ``save`` writes them to their own file, and nothing
the planner reads (frames, log metadata) carries them.
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from hoap2_description.fileio import atomic_write_bytes
from hoap2_description.models import load_mujoco_spec
from sim.exceptions import SimulationParameterError
from sim.model import ServoGains

MASS_SCALE_RANGE = (0.9, 1.1)
"""Each link's mass (and its inertia tensor, so its radius of gyration stays) is multiplied by
U(0.9, 1.1)."""
COM_OFFSET_RADIUS = 0.005
"""m: each link's centre of mass moves by a vector drawn uniformly in a ball of this radius
(link frame)."""
FRICTION_SCALE_RANGE = (0.6, 1.0)
"""The floor friction is multiplied by U(0.6, 1.0): U(0.6, 1.0) on the nominal ``FRICTION`` 1.0."""
SERVO_SCALE_RANGE = (0.6, 1.0)
"""The servo stiffness kp and, drawn separately, the servo damping kv (the same factor on every
joint) are multiplied by U(0.6, 1.0)."""
DELAY_PERIODS = (1, 2)
"""Command delay, command periods: the target commanded at period k reaches the servos at
k + d, d drawn from these with equal chance."""


@functools.cache
def massive_links() -> tuple[str, ...]:
    """The description's links that have mass, in the MuJoCo model's body order."""
    return tuple(body.name for body in load_mujoco_spec(floating_base=True).bodies
                 if body.mass > 0)


@dataclass(frozen=True)
class RobotGap:
    """The drawn perturbations of one robot.

    seed: what drew it (None for ``nominal``).   links: the links perturbed.
    mass_scale: factor per link.   com_offset: (3,) m per link, in the link's frame.
    friction_scale, stiffness_scale, damping_scale: factors.   delay_periods: command periods.
    """

    seed: int | None
    links: tuple[str, ...]
    mass_scale: tuple[float, ...]
    com_offset: tuple[tuple[float, float, float], ...]
    friction_scale: float = 1.0
    stiffness_scale: float = 1.0
    damping_scale: float = 1.0
    delay_periods: int = 0

    def __post_init__(self) -> None:
        if not len(self.links) == len(self.mass_scale) == len(self.com_offset):
            raise SimulationParameterError(
                f"RobotGap: {len(self.links)} links, {len(self.mass_scale)} mass scales and "
                f"{len(self.com_offset)} centre-of-mass offsets, expected one of each per link")
        if not (isinstance(self.delay_periods, int) and self.delay_periods >= 0):
            raise SimulationParameterError(
                f"RobotGap.delay_periods is {self.delay_periods!r}, expected an integer >= 0")

    @classmethod
    def from_seed(cls, seed: int) -> RobotGap:
        """The robot drawn from ``default_rng(seed)``; the same seed gives the same robot."""
        if not (isinstance(seed, int | np.integer) and seed >= 0):
            raise SimulationParameterError(f"sim-gap seed {seed!r}: expected an integer >= 0")
        rng = np.random.default_rng(seed)
        links = massive_links()
        mass_scale = rng.uniform(*MASS_SCALE_RANGE, len(links))
        direction = rng.normal(size=(len(links), 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        # r = R u^(1/3) makes the density uniform over the ball's volume.
        radius = COM_OFFSET_RADIUS * rng.uniform(size=len(links)) ** (1 / 3)
        offsets = direction * radius[:, None]
        return cls(
            seed=int(seed), links=links, mass_scale=tuple(map(float, mass_scale)),
            com_offset=tuple(tuple(map(float, offset)) for offset in offsets),
            friction_scale=float(rng.uniform(*FRICTION_SCALE_RANGE)),
            stiffness_scale=float(rng.uniform(*SERVO_SCALE_RANGE)),
            damping_scale=float(rng.uniform(*SERVO_SCALE_RANGE)),
            delay_periods=int(rng.choice(DELAY_PERIODS)))

    @classmethod
    def nominal(cls) -> RobotGap:
        """No perturbation: the model itself."""
        links = massive_links()
        return cls(seed=None, links=links, mass_scale=(1.0,) * len(links),
                   com_offset=((0.0, 0.0, 0.0),) * len(links))

    def servo_gains(self, gains: ServoGains) -> ServoGains:
        """``gains`` with this robot's stiffness and damping."""
        return ServoGains(kp=gains.kp * self.stiffness_scale, kv=gains.kv * self.damping_scale,
                          armature=gains.armature, damping=gains.damping)

    def perturb_links(self, spec: mujoco.MjSpec) -> None:
        """Scale each link's mass and inertia and move its centre of mass, in ``spec``."""
        for name, scale, offset in zip(self.links, self.mass_scale, self.com_offset,
                                       strict=True):
            body = spec.body(name)
            if body is None:
                raise SimulationParameterError(
                    f"RobotGap: the HOAP-2 description has no link '{name}'")
            body.mass = body.mass * scale
            body.fullinertia = np.asarray(body.fullinertia) * scale
            body.ipos = np.asarray(body.ipos) + offset

    def to_dict(self) -> dict:
        """JSON-ready: the seed, every factor and offset, and how they were drawn."""
        return {
            "seed": self.seed,
            "links": {name: {"mass_scale": scale, "com_offset_m": list(offset)}
                      for name, scale, offset in zip(self.links, self.mass_scale,
                                                     self.com_offset, strict=True)},
            "friction_scale": self.friction_scale,
            "servo_stiffness_scale": self.stiffness_scale,
            "servo_damping_scale": self.damping_scale,
            "command_delay_periods": self.delay_periods,
            "drawn_from": {
                "mass_scale": f"U{MASS_SCALE_RANGE}, inertia scaled alike",
                "com_offset_m": f"uniform in a ball of radius {COM_OFFSET_RADIUS} m, link frame",
                "friction_scale": f"U{FRICTION_SCALE_RANGE}",
                "servo_stiffness_scale": f"U{SERVO_SCALE_RANGE}",
                "servo_damping_scale": f"U{SERVO_SCALE_RANGE}",
                "command_delay_periods": f"one of {DELAY_PERIODS}",
            },
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Write ``to_dict`` as JSON to ``path`` (through a temporary file and a rename)."""
        return atomic_write_bytes(path, (json.dumps(self.to_dict(), indent=2) + "\n").encode())
