"""The reference-gait report: ``hoap2_description.walk``'s analysis of a walk, the distance its
plan advanced, and the figures printed one a line (``hoap2-gait``, ``bench/reference_gait.py``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from hoap2_description.sensors import SensorLog
from hoap2_description.walk import WalkAnalysis, analyse_walk


@dataclass(frozen=True)
class WalkReport(WalkAnalysis):
    """A ``WalkAnalysis`` (its fields, units and fall rule) and what the plan meant to do.

    planned_distance: m the trajectory's plan advanced, when known (else NaN).
    """

    planned_distance: float = float("nan")

    def format(self) -> str:
        """A human-readable summary, one figure a line."""
        fell = f"yes, at {self.fall_time:.2f} s" if self.fell else "no"
        planned = ("" if np.isnan(self.planned_distance)
                   else f" (planned {self.planned_distance:.3f} m)")
        return "\n".join([
            f"duration          {self.duration:.2f} s",
            f"fell              {fell}",
            f"steps             {self.steps} (left {self.left_steps}, right {self.right_steps})",
            f"distance          {self.distance:.3f} m{planned}",
            f"speed             {self.speed:.3f} m/s over {self.walking_time:.2f} s of walking",
            f"drift             yaw {self.yaw_drift_deg:+.2f}° (max {self.max_yaw_deg:.2f}°), "
            f"lateral {self.lateral_drift * 1000:+.1f} mm",
            "gyro RMS x/y/z    " + " / ".join(f"{v:.3f}" for v in self.gyro_rms) + " rad/s",
            f"foot force L/R    mean {self.mean_foot_force[0]:.1f} / "
            f"{self.mean_foot_force[1]:.1f} N, peak {self.peak_foot_force[0]:.1f} / "
            f"{self.peak_foot_force[1]:.1f} N",
            f"support           double {self.double_support_fraction:.0%}, single "
            f"{self.single_support_fraction:.0%}, none {self.no_support_fraction:.0%}",
        ])


def reference_walk_report(log: SensorLog, planned_distance: float = float("nan")) -> WalkReport:
    """Measure the walk recorded in ``log`` (see ``hoap2_description.walk.analyse_walk``)."""
    walk = analyse_walk(log)
    return WalkReport(**{f.name: getattr(walk, f.name) for f in dataclasses.fields(walk)},
                      planned_distance=float(planned_distance))
