"""``BalanceFilter``: make a run of joint targets one the robot can stand through.

A motion retargeted from a human, scaled about the home pose and re-timed by the planner is not
balanced for HOAP-2: its centre of mass does not travel over the soles the way a walk needs,
the sole that should carry the robot is tilted or slides, and the trunk twists faster than the
stance foot's friction can hold. The filter keeps where and when the feet step and what the
rest of the body does, and corrects the legs so that, frame by frame:

1. **Where the robot is** (``sole_odometry``): the support sole is taken flat on the floor and
   not slipping. Which sole supports comes from the motion's own contacts when the run has them
   (a ``ContactSchedule`` of the source's stance, by phase; a frame in which it has neither
   sole on the floor, a flight, is double support: ``flight_as_double_support``); otherwise
   the lower sole supports and the other takes over when it is lower by ``contact_height``:
   in the trunk's frame, which misjudges splayed, rolled soles (a sidestep's). Chaining the
   support soles gives the world poses of the trunk and both soles. With ``straighten`` the
   mean turn per step of the motion is removed (a cycle that turns a few degrees per cycle,
   repeated, walks in a circle).
2. **Where the feet are** (``plant_feet``): a sole in contact (the run's contacts, else within
   ``contact_height`` of the floor) is in stance and held flat where it landed; a lift shorter
   than ``min_swing`` is contact noise and the foot stays planted; in swing the sole follows the
   motion, moved smoothly from where it lifted off to where it will land, never below the
   floor. A motion scaled down lifts its soles less: one that never rises ``contact_height``
   would stay planted all the run while the other sole stepped on, and the legs would split a
   step further apart each cycle. So a sole that rises less than ``contact_height /
   low_lift_share`` while the motion moves it on is judged by its own lift instead (down below
   ``low_lift_share`` of it) and lifted that high in its swing, where the motion's few
   millimetres would drag it.
3. **Where the centre of mass goes**: its zero-moment point should follow the support soles
   (``hoap2_description.support.support_path``); the linear-inverted-pendulum path of that ZMP
   (``hoap2_description.support.com_path``) is the horizontal target. The CoM height is the
   motion's own, low-passed (``com_height_smoothing``): the jerks of a fast human motion on a
   small robot otherwise come out as vertical bounces.
4. **The whole body** (placo ``KinematicsSolver``): soles at their poses (``feet_weight``), CoM
   at its target (``com_weight``), trunk at the motion's orientation with its heading
   low-passed (``heading_smoothing``: the twist of the pelvis at each step is what spins the
   robot on its stance foot), the joints near the motion's (``posture_weight``). Only the
   walking joints move; the others keep their targets.

This is a kinematic filter in the family of Nakaoka's and Yamane's dynamics filters for
humanoid motion retargeting, with the linear inverted pendulum standing in for full dynamics.
It is not in the thesis, whose robot stood through its scaled motions; the simulated HOAP-2
does not (docs/experiments/2026-12-13-balance-filter.md).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields

import numpy as np

from hoap2_description.angles import wrap_angle
from hoap2_description.joints import JOINT_NAMES, WALKING_JOINTS
from hoap2_description.poses import SIDES, SOLE_FRAMES
from hoap2_description.support import com_path, drop_short_runs, runs, support_path
from hoap2_description.trajectory import minimum_jerk_profile
from planner.exceptions import BalanceError

"""Sole order of every (…, 2, …) array here."""
MAX_ZMP_CORRECTION = 0.05
"""m: a larger ZMP error (a frame with almost no load, whose ZMP is ill-defined) is clipped."""
ZMP_ERROR_SMOOTHING = 0.03
"""s: σ of the Gaussian that smooths the ZMP error before it corrects the reference."""
LOW_LIFT_MIN_TRAVEL = 0.02
"""m: a sole whose lift is judged by ``BalanceOptions.low_lift_share`` steps only if the
motion moves it this far over the run (in the odometry's world, either axis):
the knee bends of a sway lift a sole 3–6 mm and move it 3–6 mm, CMU 07_01 scaled to 0.5–0.7
moves its low soles 16–25 cm over four cycles."""


@dataclass(frozen=True)
class BalanceOptions:
    """Settings of the ``BalanceFilter`` (SI units).

    contact_height: m, a sole this close to the floor (in the odometry's world) carries weight.
    min_swing: s, a lift shorter than this is noise: the foot stays planted.
    min_clearance: m, the least height of a swinging sole at mid-swing (a half sine over the
        swing; 0: the motion's own height, never below the floor).
    low_lift_share: judging contacts from heights, a sole whose highest point in the run is
        between ``low_lift_share · contact_height`` and ``contact_height / low_lift_share`` is
        down below ``low_lift_share`` of that point instead of below ``contact_height``, and
        swings at least ``contact_height / low_lift_share`` high at mid-swing, if the motion
        moves it somewhere (``LOW_LIFT_MIN_TRAVEL``); 0: the ``contact_height`` rule alone.
        CMU 07_01 at scale 0.7 lifts its left sole 4.4 mm: judged down throughout, that sole
        stayed planted while the right stepped on, and the soles split 3.4 cm further apart
        each cycle; swung at its own 4 mm it drags, and half the runs fell
        (docs/experiments/2026-12-18-low-lifts.md). A lower peak is the floor's noise, and
        the sole stays planted.
    zmp_smoothing: s, σ of the Gaussian that smooths the support path (the ZMP reference).
    com_height_smoothing: s, σ of the low-pass of the CoM height (0: the motion's own height).
    heading_smoothing: s, σ of the low-pass of the trunk's heading (0: the motion's own).
    odometry_smoothing: s, σ of the low-pass of the odometry's trunk poses: where the support
        passes to a sole that is not coplanar with the last one, pressing the new sole flat
        turns the world by their relative tilt in one frame (0: no smoothing).
    straighten: remove the motion's mean turn per step.
    feet_weight, com_weight, trunk_weight, posture_weight: the solver's task weights (feet
        per m² and rad², CoM per m², trunk per rad², posture per rad²).
    iterations: solver steps per frame, from the motion's own posture.
    zmp_iterations: passes that correct the CoM path by the multibody ZMP's error (the
        pendulum ignores the limbs' and trunk's momentum): each re-plans the CoM for the ZMP
        reference moved against the error the last pass left (``multibody_zmp``).
    zmp_gain: fraction of that error each pass corrects.
    """

    contact_height: float = 0.005
    min_swing: float = 0.05
    min_clearance: float = 0.0
    low_lift_share: float = 0.5
    zmp_smoothing: float = 0.1
    com_height_smoothing: float = 0.05
    heading_smoothing: float = 0.2
    odometry_smoothing: float = 0.05
    straighten: bool = True
    feet_weight: float = 1e5
    com_weight: float = 100.0
    trunk_weight: float = 1.0
    posture_weight: float = 0.1
    iterations: int = 6
    zmp_iterations: int = 0
    zmp_gain: float = 1.0

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if field.name == "straighten":
                if not isinstance(value, bool):
                    raise BalanceError(f"BalanceOptions.straighten is {value!r}, expected a "
                                       "bool")
            elif not (np.isfinite(value) and value >= 0):
                raise BalanceError(f"BalanceOptions.{field.name} is {value!r}, expected a "
                                   "finite number >= 0")
        for name in ("iterations", "zmp_iterations"):
            if not isinstance(getattr(self, name), int) or isinstance(getattr(self, name), bool):
                raise BalanceError(f"BalanceOptions.{name} is {getattr(self, name)!r}, "
                                   "expected an int")
        if self.contact_height <= 0 or self.iterations < 1:
            raise BalanceError("BalanceOptions.contact_height must be > 0 and iterations >= 1")
        if self.low_lift_share >= 1:
            raise BalanceError(f"BalanceOptions.low_lift_share is {self.low_lift_share!r}, "
                               "expected 0 (off) or a share in (0, 1)")


@dataclass(frozen=True)
class ContactSchedule:
    """Which soles are on the floor along a cycle, by motion phase: the source motion's stance
    (``planner.pipeline.motion_contacts``), for runs whose phase timing a plan changed.

    phase: (K,) rad, the φ of the cycle's rows, in [0, 2π).
    contacts: (K, 2) bool, the soles on the floor at those rows (``SIDES`` order).
    """

    phase: np.ndarray
    contacts: np.ndarray

    def __post_init__(self) -> None:
        phase = np.asarray(self.phase, dtype=float)
        contacts = np.asarray(self.contacts, dtype=bool)
        if phase.ndim != 1 or len(phase) < 1 or contacts.shape != (len(phase), 2):
            raise BalanceError(f"ContactSchedule has phase {phase.shape} and contacts "
                               f"{contacts.shape}, expected (K,) and (K, 2)")
        if not np.all(np.isfinite(phase)):
            raise BalanceError("ContactSchedule.phase is not finite")
        object.__setattr__(self, "phase", np.mod(phase, 2 * np.pi))
        object.__setattr__(self, "contacts", contacts)

    def at(self, phase: np.ndarray) -> np.ndarray:
        """(N, 2) bool contacts at (N,) phases, rad: those of the nearest row by phase."""
        gap = np.abs(wrap_angle(np.asarray(phase, dtype=float)[:, None] - self.phase[None]))
        return self.contacts[np.argmin(gap, axis=1)]


@dataclass(frozen=True)
class Odometry:
    """World poses of a run assuming the support sole is flat and does not slip.

    trunk: (T, 4, 4) trunk poses.  soles: (T, 2, 4, 4) sole poses (``SIDES`` order).
    support: (T,) index of the support sole.  com_in_trunk: (T, 3) CoM in the trunk frame, m.
    turn_removed: rad per step taken out by ``straighten`` (0 without it).
    """

    trunk: np.ndarray
    soles: np.ndarray
    support: np.ndarray
    com_in_trunk: np.ndarray
    turn_removed: float

    @property
    def com(self) -> np.ndarray:
        """(T, 3) CoM in the world, m."""
        return (np.einsum("tij,tj->ti", self.trunk[:, :3, :3], self.com_in_trunk)
                + self.trunk[:, :3, 3])


@dataclass(frozen=True)
class BalancedRun:
    """q: (T, 25) the balanced joint targets, rad, canonical order.
    stance: (T, 2) bool, soles planted.  soles: (T, 2, 4, 4) their world poses.
    zmp_reference: (T, 2) m, the ZMP path the CoM target was planned for.
    com_target, com: (T, 3) m, the CoM target and the CoM the solver reached.
    base_pose: (T, 7) the solved trunk pose (x, y, z, qx, qy, qz, qw).
    odometry: the motion's ``Odometry`` before the correction.
    """

    q: np.ndarray
    stance: np.ndarray
    soles: np.ndarray
    zmp_reference: np.ndarray
    com_target: np.ndarray
    com: np.ndarray
    base_pose: np.ndarray
    odometry: Odometry

    @property
    def com_error(self) -> np.ndarray:
        """(T,) horizontal distance of the reached CoM from its target, m."""
        return np.linalg.norm(self.com[:, :2] - self.com_target[:, :2], axis=1)


def flat(pose: np.ndarray) -> np.ndarray:
    """(4, 4) the pose on the floor under ``pose``: same x, y and heading, z = 0, level."""
    result = np.eye(4)
    result[:2, :2] = rotation_z(heading(pose[:3, :3]))[:2, :2]
    result[:2, 3] = pose[:2, 3]
    return result


def rotation_z(angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` rad about z."""
    return rotations_z(np.array([angle]))[0]


def rotations_z(angles: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations by (T,) ``angles`` rad about z."""
    c, s = np.cos(angles), np.sin(angles)
    out = np.zeros((len(angles), 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = c, -s, s, c
    out[:, 2, 2] = 1.0
    return out


def heading(rotation: np.ndarray) -> float:
    """Yaw of a (3, 3) rotation, rad."""
    return float(headings(rotation[None])[0])


def headings(rotations: np.ndarray) -> np.ndarray:
    """(T,) yaw, rad, of (T, 3, 3) rotations."""
    return np.arctan2(rotations[:, 1, 0], rotations[:, 0, 0])


def smooth_poses(poses: np.ndarray, sigma: float) -> np.ndarray:
    """(T, 4, 4) poses low-passed by a Gaussian of ``sigma`` frames: positions and rotation
    matrices filtered entry by entry, each rotation then projected back onto SO(3) (the
    nearest rotation, by SVD)."""
    from scipy.ndimage import gaussian_filter1d

    smooth = gaussian_filter1d(poses, sigma, axis=0, mode="nearest")
    u, _, vt = np.linalg.svd(smooth[:, :3, :3])
    smooth[:, :3, :3] = u @ vt
    smooth[:, 3] = (0.0, 0.0, 0.0, 1.0)
    return smooth


class BalanceFilter:
    """Balances runs of joint targets (see the module docstring); holds one placo solver."""

    def __init__(self, options: BalanceOptions | None = None) -> None:
        import placo

        from hoap2_description.models import URDF_PATH

        self.options = options or BalanceOptions()
        self.robot = placo.RobotWrapper(str(URDF_PATH), placo.Flags.ignore_collisions)
        self._q_index = np.array([self.robot.get_joint_offset(n) for n in JOINT_NAMES])
        solver = placo.KinematicsSolver(self.robot)
        solver.enable_joint_limits(True)
        solver.enable_velocity_limits(False)  # a filtered frame starts from its own posture
        for name in JOINT_NAMES:
            if name not in WALKING_JOINTS:
                solver.mask_dof(name)
        o = self.options
        self.sole_tasks = []
        for side in SIDES:
            task = solver.add_frame_task(SOLE_FRAMES[side], np.eye(4))
            task.configure(f"{side}_sole", "soft", o.feet_weight, o.feet_weight)
            self.sole_tasks.append(task)
        self.com_task = solver.add_com_task(np.zeros(3))
        self.com_task.configure("com", "soft", o.com_weight)
        self.trunk_task = solver.add_orientation_task("trunk", np.eye(3))
        self.trunk_task.configure("trunk", "soft", o.trunk_weight)
        self.posture_task = solver.add_joints_task()
        self.posture_task.configure("posture", "soft", o.posture_weight)
        solver.add_regularization_task(1e-6)
        self.solver = solver
        self._walking = [i for i, n in enumerate(JOINT_NAMES) if n in WALKING_JOINTS]

    def __call__(self, targets: np.ndarray, rate: float,
                 contacts: np.ndarray | None = None, rows: slice | None = None) -> BalancedRun:
        """Balance (T, 25) joint targets, rad, commanded at ``rate`` Hz, starting at rest;
        ``contacts``: (T, 2) bool, the soles on the floor in each frame (``SIDES`` order), if
        known (else judged from the soles' heights; frames with neither sole down are taken
        as both, ``flight_as_double_support``). ``rows``: the frames to solve (default:
        all). Every frame is planned (odometry, feet, CoM path: they look ahead and behind),
        but only these are solved; the others keep their targets in ``q``, and their ``com``
        and ``base_pose`` are NaN. With ``zmp_iterations`` every pass but the last solves all
        frames (a pass corrects by the whole motion's ZMP)."""
        from scipy.ndimage import gaussian_filter1d

        targets = np.asarray(targets, dtype=float)
        if targets.ndim != 2 or targets.shape[1] != len(JOINT_NAMES) or len(targets) < 2:
            raise BalanceError(f"targets have shape {targets.shape}, expected (T ≥ 2, "
                               f"{len(JOINT_NAMES)})")
        if not np.all(np.isfinite(targets)):
            raise BalanceError("targets contain NaN or infinite values")
        if not (np.isfinite(rate) and rate > 0):
            raise BalanceError(f"rate is {rate}, expected Hz > 0")
        if contacts is not None:
            contacts = np.asarray(contacts, dtype=bool)
            if contacts.shape != (len(targets), 2):
                raise BalanceError(f"contacts have shape {contacts.shape}, expected "
                                   f"({len(targets)}, 2)")
            contacts = flight_as_double_support(contacts)
        o = self.options
        odometry = self.odometry(targets, rate, contacts)
        soles, stance = plant_feet(odometry, o.contact_height, round(o.min_swing * rate),
                                   o.min_clearance, contacts, o.low_lift_share)
        zmp = support_path(soles[:, :, :3, 3], stance, rate, o.zmp_smoothing)
        com = odometry.com
        height = float(np.mean(com[:, 2]))
        com_target = np.column_stack([
            com_path(zmp, rate, height),
            gaussian_filter1d(com[:, 2], o.com_height_smoothing * rate, mode="nearest")
            if o.com_height_smoothing > 0 else com[:, 2]])
        trunk = odometry.trunk[:, :3, :3].copy()
        if o.heading_smoothing > 0:
            yaw = np.unwrap(headings(trunk))
            smooth = gaussian_filter1d(yaw, o.heading_smoothing * rate, mode="nearest")
            trunk = np.einsum("tij,tjk->tik", rotations_z(smooth - yaw), trunk)
        every = range(len(targets))
        solved = every if rows is None else every[rows]
        q, reached, base = self._solve(targets, odometry.trunk, soles, com_target, trunk,
                                       every if o.zmp_iterations else solved)
        reference = zmp
        for k in range(o.zmp_iterations):
            # the ZMP the solved motion needs, against the support path it should follow
            error = np.clip(np.nan_to_num(multibody_zmp(q, base, rate)[0] - zmp),
                            -MAX_ZMP_CORRECTION, MAX_ZMP_CORRECTION)
            reference = reference - o.zmp_gain * gaussian_filter1d(
                error, ZMP_ERROR_SMOOTHING * rate, axis=0, mode="nearest")
            com_target[:, :2] = com_path(reference, rate, height)
            q, reached, base = self._solve(targets, odometry.trunk, soles, com_target, trunk,
                                           solved if k == o.zmp_iterations - 1 else every)
        return BalancedRun(q, stance, soles, zmp, com_target, reached, base, odometry)

    def odometry(self, targets: np.ndarray, rate: float,
                 contacts: np.ndarray | None = None) -> Odometry:
        """``Odometry`` of (T, 25) targets at ``rate`` Hz (the module docstring, step 1);
        ``contacts`` as ``__call__``'s."""
        n = len(targets)
        # a run repeats its postures (the held home pose, the cycles): each is computed once
        postures, inverse = np.unique(targets, axis=0, return_inverse=True)
        local = np.empty((len(postures), 2, 4, 4))
        com_in_trunk = np.empty((len(postures), 3))
        for k, posture in enumerate(postures):
            self._set_configuration(posture, np.eye(4))
            for s, side in enumerate(SIDES):
                local[k, s] = self.robot.get_T_world_frame(SOLE_FRAMES[side])
            com_in_trunk[k] = self.robot.com_world()
        inverse = inverse.reshape(-1)
        local, com_in_trunk = local[inverse], com_in_trunk[inverse]
        support = np.empty(n, dtype=int)
        side = int(np.argmin(local[0, :, 2, 3]))
        if contacts is not None and contacts[0].sum() == 1:
            side = int(np.argmax(contacts[0]))
        for t in range(n):
            if contacts is not None:
                # the support passes when its sole lifts while the other is down
                if contacts[t, 1 - side] and not contacts[t, side]:
                    side = 1 - side
            elif local[t, 1 - side, 2, 3] < local[t, side, 2, 3] - self.options.contact_height:
                side = 1 - side
            support[t] = side
        switches = np.flatnonzero(np.diff(support)) + 1
        steps = {t: flat(np.linalg.inv(local[t, support[t - 1]]) @ local[t, support[t]])
                 for t in switches}
        turn = (float(np.mean([heading(step[:3, :3]) for step in steps.values()]))
                if self.options.straighten and steps else 0.0)
        # the support sole's world pose: the anchor, moved on at each change of support
        anchors = [np.eye(4)]
        for t in switches:
            step = steps[t].copy()
            # the heading turns less by `turn`; the step's direction by half of it
            step[:3, :3] = rotation_z(-turn) @ step[:3, :3]
            step[:3, 3] = rotation_z(-turn / 2) @ step[:3, 3]
            anchors.append(anchors[-1] @ step)
        anchor = np.array(anchors)[np.searchsorted(switches, np.arange(n), side="right")]
        trunk = anchor @ np.linalg.inv(local[np.arange(n), support])
        if self.options.odometry_smoothing > 0:
            trunk = smooth_poses(trunk, self.options.odometry_smoothing * rate)
        soles = np.einsum("tij,tsjk->tsik", trunk, local)
        return Odometry(trunk, soles, support, com_in_trunk, turn)

    def _set_configuration(self, q: np.ndarray, trunk: np.ndarray) -> None:
        import pinocchio

        state = self.robot.state.q.copy()
        state[self._q_index] = q
        state[:3] = trunk[:3, 3]
        state[3:7] = pinocchio.Quaternion(trunk[:3, :3]).coeffs()
        self.robot.state.q = state
        self.robot.update_kinematics()

    def _solve(self, targets, trunk_poses, soles, com_target, trunk_rotations, frames: range):
        """(q (T, 25) rad, CoM reached (T, 3) m, trunk pose (T, 7)) of the whole-body solve of
        ``frames``; the other frames' q are their targets, their CoM and pose NaN."""
        n = len(targets)
        q = targets.copy()
        reached = np.full((n, 3), np.nan)
        base = np.full((n, 7), np.nan)
        for t in frames:
            self._set_configuration(targets[t], trunk_poses[t])
            for s, task in enumerate(self.sole_tasks):
                task.T_world_frame = soles[t, s]
            self.com_task.target_world = com_target[t]
            self.trunk_task.R_world_frame = trunk_rotations[t]
            self.posture_task.set_joints({JOINT_NAMES[i]: float(targets[t, i])
                                          for i in self._walking})
            for _ in range(self.options.iterations):
                self.solver.solve(True)
                self.robot.update_kinematics()
            state = self.robot.state.q
            q[t] = state[self._q_index]
            reached[t] = self.robot.com_world()
            base[t] = state[:7]
        return q, reached, base


def flight_as_double_support(contacts: np.ndarray) -> np.ndarray:
    """(T, 2) bool contacts with every frame that has neither sole on the floor taken as both
    on it. A human sidestep can be a gallop whose weight passes from one foot to the other
    through a flight phase (CMU 06_09: 0.17 s per cycle with both feet off the floor); the
    robot, whose filter gives it no flight, otherwise stays on the last sole through it and
    passes its weight in one frame at the landing: the support path jumps a step's width and
    the centre of mass never gets over the new sole, which a slowed cycle does not survive.
    As double support the weight passes over the flight's duration, both soles planted."""
    contacts = np.array(contacts, dtype=bool)
    contacts[~contacts.any(axis=1)] = True
    return contacts


def plant_feet(odometry: Odometry, contact_height: float, min_swing_frames: int,
               min_clearance: float = 0.0, contacts: np.ndarray | None = None,
               low_lift_share: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """((T, 2, 4, 4) sole poses, (T, 2) stance) from the odometry's soles: planted flat where
    they land, swings moved smoothly from lift-off to landing (module docstring, step 2).
    ``contacts``: (T, 2) bool soles on the floor, if known (else below ``contact_height``, or
    for a low lift by ``low_lift_share``: ``BalanceOptions``)."""
    import pinocchio

    soles = odometry.soles
    planted = soles.copy()
    stance = np.zeros(soles.shape[:2], dtype=bool)
    for s in range(2):
        height = soles[:, s, 2, 3]
        limit, swing_height = contact_height, min_clearance
        if contacts is None and low_lift_share > 0:
            peak = float(height.max())
            travel = float(np.ptp(soles[:, s, :2, 3], axis=0).max())
            if (low_lift_share * contact_height <= peak < contact_height / low_lift_share
                    and travel >= LOW_LIFT_MIN_TRAVEL):
                limit = low_lift_share * peak
                swing_height = max(min_clearance, contact_height / low_lift_share)
        down = height < limit if contacts is None else contacts[:, s]
        low = down | (odometry.support == s)
        stance[:, s] = drop_short_runs(low, value=False, min_run=max(min_swing_frames, 1))
        segments = runs(stance[:, s])
        placed = {}
        for start, stop, on in segments:
            if on:
                carried = np.flatnonzero(odometry.support[start:stop] == s)
                # where the odometry put it as the support sole, else where it came down
                placed[start] = flat(soles[start + (carried[0] if len(carried) else 0), s])
                planted[start:stop, s] = placed[start]
        for k, (start, stop, on) in enumerate(segments):
            if on:
                continue
            lift = (_offset(placed[segments[k - 1][0]], soles[start - 1, s]) if k > 0
                    else None)
            land = (_offset(placed[segments[k + 1][0]], soles[stop, s])
                    if k + 1 < len(segments) else None)
            lift, land = lift or land, land or lift
            if lift is None:  # never in stance: the motion's own sole path
                continue
            clearance = swing_height * np.sin(np.pi * (np.arange(stop - start) + 1)
                                               / (stop - start + 1))
            for w, t, least in zip(minimum_jerk_profile(stop - start), range(start, stop),
                                   clearance, strict=True):
                pose = soles[t, s].copy()
                pose[:3, :3] = pinocchio.exp3((1 - w) * lift[1] + w * land[1]) @ pose[:3, :3]
                pose[:3, 3] += (1 - w) * lift[0] + w * land[0]
                pose[2, 3] = max(pose[2, 3], least)
                planted[t, s] = pose
    return planted, stance


def _offset(target: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(translation (3,) m, rotation vector (3,) rad, world frame) taking ``pose`` to
    ``target`` (both (4, 4))."""
    import pinocchio

    return target[:3, 3] - pose[:3, 3], pinocchio.log3(target[:3, :3] @ pose[:3, :3].T)


@functools.cache
def _floating_base_model():
    """The floating-base Pinocchio model, loaded once: ``multibody_zmp`` runs once per pass."""
    from hoap2_description.models import load_pinocchio_model

    return load_pinocchio_model()


def multibody_zmp(q: np.ndarray, base_pose: np.ndarray, rate: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """((T, 2) m, (T,) N): the zero-moment point on the floor (z = 0) and the vertical contact
    force a motion needs, from floating-base inverse dynamics (Pinocchio RNEA) of (T, 25) joint
    angles and (T, 7) trunk poses sampled at ``rate`` Hz (velocities and accelerations by
    central differences)."""
    import pinocchio

    from hoap2_description.configuration import to_pinocchio_q

    model = _floating_base_model()
    data = model.createData()
    states = np.array([to_pinocchio_q(model, qt, bt) for qt, bt in zip(q, base_pose, strict=True)])
    n = len(states)
    before, after = np.maximum(np.arange(n) - 1, 0), np.minimum(np.arange(n) + 1, n - 1)
    velocity = np.array([pinocchio.difference(model, states[b], states[a]) * rate / (a - b)
                         for b, a in zip(before, after, strict=True)])
    acceleration = np.gradient(velocity, 1.0 / rate, axis=0)
    zmp, vertical = np.empty((n, 2)), np.empty(n)
    for t in range(n):
        tau = pinocchio.rnea(model, data, states[t], velocity[t], acceleration[t])
        pinocchio.forwardKinematics(model, data, states[t])  # RNEA leaves oMi unset
        wrench = data.oMi[1].act(pinocchio.Force(tau[:3], tau[3:6]))  # about the world origin
        force, moment = wrench.linear, wrench.angular
        vertical[t] = force[2]
        zmp[t] = (-moment[1] / force[2], moment[0] / force[2])
    return zmp, vertical
