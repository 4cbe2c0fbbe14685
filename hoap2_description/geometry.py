"""HOAP-2's soles: where each sits under its ankle and how large it is, m.

The URDF generator (``build_urdf``) draws the feet from these figures; the IK, the planner and
the foot-sensor layout (``sensors``) use the same ones. Sources as in ``README.md``.
"""

ANKLE_TO_SOLE = 0.0405
"""[W]: ankle axes to the bottom of the force plate (the sole frame); [V6] says 0.037 without
the plate."""

SOLE_AHEAD_OF_ANKLE = 0.011
"""[W]: the force plate's centre (the sole frame) ahead of the ankle axes."""

SOLE_SIZE = (0.094, 0.062)
"""[W]: the force plate, x (along) by y (across)."""

FOOT_SENSOR_SPAN = (0.083, 0.047)
"""HOAP-3's sole force sensors (no HOAP-2 figures are public): the corners of a rectangle this
long along x by this wide across y, centred on the sole frame."""
