"""Marker inverse kinematics: robot-scale target points → HOAP-2 joint angles, frame by frame.

Each target is a point fixed on a robot link (a frame name and an offset in that frame); the
solver moves the floating base and the free joints so that the points follow their targets in
the weighted least-squares sense, one frame at a time, warm-started from the previous frame:

- joint position limits are hard constraints of every QP step;
- joint speed limits are hard too: before each frame the position bounds are narrowed to what the
  servos can reach from the previous frame in one frame period;
- a weak joint-space task pulls toward the previous frames moved on at constant speed
  (regularisation: it damps jitter without making smooth motion lag);
- a foot in stance (detected from the data, see ``stance``) is locked where it touched down and
  settled flat onto the floor; a sole corner that goes below the floor is pushed back onto it
  (a soft task on its height for the rest of the frame, re-solved until no new corner is below);
  soles are kept level across, which the centre-line foot targets leave free;
- the waist, neck and grippers stay at home unless a target lies beyond them.

Targets are solved at robot scale, weighted so that the human-scale error is what is minimised;
what cannot be followed is left as a residual, reported per target and frame (see ``quality``).
Each Gauss–Newton step (kinematics, Jacobian and a daqp QP) is one compiled call (``ik_step``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from hoap2_description.configuration import LOWER_LIMITS, UPPER_LIMITS, VELOCITY_LIMITS
from hoap2_description.joints import JOINT_NAMES, LEG_JOINTS, WALKING_JOINTS
from hoap2_description.models import URDF_PATH
from hoap2_description.poses import SIDES
from hoap2_description.support import com_path, support_path
from retarget.exceptions import RetargetError
from retarget.ik_step import IKStep
from retarget.stance import StanceThresholds, detect_stance

YAW_JOINTS = tuple(f"{side}_{joint}" for side in SIDES for joint in ("hip_yaw", "arm_yaw"))
"""The joints ``IKOptions.yaw_weight`` holds toward home."""
ANKLE_ROLL_JOINTS = {side: f"{side}_ankle_roll" for side in SIDES}


@dataclass(frozen=True)
class IKOptions:
    """Solver settings; every field can be passed by name to ``retarget_file(**ik_options)``.

    max_iterations: QP steps per frame at most (warm-started, so 1-3 are usually enough).
    first_frame_iterations: QP steps for the first frame, which starts from the home pose.
    tolerance: a frame has converged when no joint moves more than this in one step, rad (m for
        the base).
    posture_weight: weight of the pull toward the previous frames' joint angles, extrapolated
        at constant speed (per rad², against 1 per m² of robot-scale target error times the
        target's weight).
    damping: weight (per rad², m²) of each step's size (regularisation of the QP steps).
    velocity_limits: enforce the joints' speed limits (joints.py) between frames.
    upper_body_weight: factor on the weights of targets above the pelvis (arms, torso, head):
        their human and robot proportions differ most, and they should not drag the legs.
    level_weight: weight (per rad²) of keeping each sole level across (no roll), which the
        targets on a foot's centre line leave free.
    pitch_level_weight: weight (per rad²) of keeping each sole level along its length too (no
        pitch) in every frame, swing included; 0 (default) lets the foot pitch as the human's
        does. HOAP-2 has no toes: the human's heel strike and toe-off, shrunk by the planner's
        scaling, leave the swing sole tilted while it still touches the floor.
    yaw_weight: weight (per rad²) of keeping the hip and arm yaw joints at their home angles
        (feet and arms pointing along the trunk's heading); 0 (default) leaves them to the
        targets. The leg and arm targets hardly constrain the rotation about the limb's own
        axis, so without it the yaw joints absorb marker error and swing far wider than a
        human's hip rotation (about ±8°).
    stance_weight, floor_weight: weights of the stance-foot lock (per m², rad²) and of a sole
        corner's height while it is pushed back onto the floor (per m²). At 1000 the skeleton
        presets' waist target (which pulls the trunk) let the locked foot slide up to 4.9 mm/s;
        3000 holds it under 1.7 mm/s for +0.05 mm of lower-body RMS
        (docs/experiments/2026-12-17-waist-pitch-2.md).
    balance_weight: weight (per m²) of keeping the robot's centre of mass over its support
        (``hoap2_description.support``); 0 (default) follows the human's pelvis instead. The
        robot's mass is distributed unlike the human's (HOAP-2's trunk CoM lies behind its
        hips), so the human's CoM path can leave the robot's CoM far outside its soles.
    balance_smoothing: s, σ of the Gaussian that smooths the support path over time, so the
        CoM moves toward the next stance foot before the other one lifts.
    stance_settle: time over which a landed foot is brought flat onto the floor, s.
    stance_height, stance_speed, stance_min_duration: stance detection (see ``stance``), robot
        scale, m, m/s, s.
    free_joints: the joints the solver may move; ``None``: the 20 walking joints plus any joint a
        target lies beyond.
    """

    max_iterations: int = 3
    first_frame_iterations: int = 100
    tolerance: float = 1e-5
    posture_weight: float = 1e-3
    damping: float = 1e-6
    velocity_limits: bool = True
    upper_body_weight: float = 0.1
    level_weight: float = 1e-3
    pitch_level_weight: float = 0.0
    yaw_weight: float = 0.0
    stance_weight: float = 3000.0
    stance_settle: float = 0.1
    floor_weight: float = 100.0
    balance_weight: float = 0.0
    balance_smoothing: float = 0.1
    stance_height: float = StanceThresholds.height
    stance_speed: float = StanceThresholds.speed
    stance_min_duration: float = StanceThresholds.min_duration
    free_joints: tuple[str, ...] | None = None

    @classmethod
    def from_kwargs(cls, **options) -> IKOptions:
        """Options from keyword arguments; an unknown name raises ``RetargetError``."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise RetargetError(f"unknown IK option(s) {', '.join(unknown)}; "
                                f"expected some of {', '.join(sorted(known))}")
        if options.get("free_joints") is not None:
            options["free_joints"] = tuple(options["free_joints"])
        return cls(**options)

    @property
    def stance_thresholds(self) -> StanceThresholds:
        return StanceThresholds(self.stance_height, self.stance_speed, self.stance_min_duration)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class IKSolution:
    """What the solver produced for a clip of T frames with K targets.

    joint_names: the 25 joints, canonical order (columns of ``q``).
    q: (T, 25) joint angles, rad.
    base_pose: (T, 7) pose of ``trunk``: x, y, z (m), qx, qy, qz, qw.
    residuals: (T, K) distance between each target and its robot point, m at robot scale;
        NaN where the target was missing.
    robot_points: (T, K, 3) where the robot's target points ended up, m, world.
    stance: (T, 2) bool, left and right foot locked in stance.
    sole_positions: (T, 2, 3) left and right sole frame positions, m.
    corner_heights: (T, 2, 4) heights of the four sole corners of each foot above the floor, m.
    iterations: (T,) QP steps used per frame.
    free_joints: the joints the solver moved.
    held: (T,) bool, frames without any valid target (the previous pose is held).
    """

    joint_names: tuple[str, ...]
    q: np.ndarray
    base_pose: np.ndarray
    residuals: np.ndarray
    robot_points: np.ndarray
    stance: np.ndarray
    sole_positions: np.ndarray
    corner_heights: np.ndarray
    iterations: np.ndarray
    free_joints: tuple[str, ...]
    held: np.ndarray


class MarkerIK:
    """Per-frame marker IK for HOAP-2.

    frames: (K,) robot link each target is fixed to.
    offsets: (K, 3) target point in its link frame, m (robot scale).
    weights: (K,) relative weight of each target (0 ignores it).
    error_scale: (K,) factor from a robot-scale error to the error that matters (the
        human-scale one, ``RobotTargets.human_scale``); the squared errors are weighted by its
        square, so the solver minimises the human-scale error that the report measures.
    """

    def __init__(self, frames: Sequence[str], offsets: np.ndarray, weights: np.ndarray,
                 options: IKOptions | None = None, urdf_path: Path = URDF_PATH,
                 error_scale: np.ndarray | None = None):
        import pinocchio

        self.frames = tuple(frames)
        self.offsets = np.asarray(offsets, dtype=float).reshape(len(self.frames), 3)
        self.weights = np.asarray(weights, dtype=float).reshape(len(self.frames))
        if error_scale is not None:
            scale = np.nan_to_num(np.asarray(error_scale, dtype=float), nan=1.0)
            self.weights = self.weights * (scale / np.median(scale)) ** 2
        self.options = options = options or IKOptions()
        urdf_text = Path(urdf_path).read_text()
        self.model = model = pinocchio.buildModelFromXML(urdf_text,
                                                         pinocchio.JointModelFreeFlyer())
        """The robot's Pinocchio model (free-flyer base); states are its (nq,) configurations."""
        links = sorted(f.name for f in model.frames if f.type == pinocchio.FrameType.BODY)
        for frame in self.frames:
            if frame not in links:
                raise RetargetError(f"target frame '{frame}' is not a link of the robot; "
                                    f"expected one of {', '.join(links)}")
        self.joint_names = JOINT_NAMES
        self._q_index = np.array([model.joints[model.getJointId(n)].idx_q
                                  for n in self.joint_names])
        self.free_joints = options.free_joints or self._default_free_joints()
        unknown = sorted(set(self.free_joints) - set(self.joint_names))
        if unknown:
            raise RetargetError(f"free_joints has unknown joint(s) {', '.join(unknown)}")
        free = np.array([n in self.free_joints for n in self.joint_names])
        self._free_q_index = self._q_index[free]
        self._free_speed = VELOCITY_LIMITS[free]
        legs = set(LEG_JOINTS)
        self.lower_body = np.array([self.joints_above(k) <= legs for k in range(len(self.frames))])
        """(K,) bool: targets on the pelvis or the legs."""
        self.weights = np.where(self.lower_body, self.weights,
                                self.weights * options.upper_body_weight)
        self.foot_targets = {side: self._targets_beyond(ANKLE_ROLL_JOINTS[side]) for side in SIDES}
        free_names = [n for n in self.joint_names if n in self.free_joints]
        self._steps = IKStep(model, self.frames, free_names, urdf_text)
        parameters = self._steps.parameters
        parameters.target_offsets[:] = self.offsets
        parameters.limits_lower[:] = LOWER_LIMITS[free]
        parameters.limits_upper[:] = UPPER_LIMITS[free]
        parameters.floor_weight[0] = options.floor_weight
        parameters.posture_weight[0] = options.posture_weight
        parameters.yaw_weights[:] = [options.yaw_weight if n in YAW_JOINTS else 0.0
                                     for n in free_names]
        parameters.level_weight[0] = options.level_weight
        parameters.pitch_level_weight[0] = options.pitch_level_weight
        parameters.damping[0] = options.damping

    # -- set-up ---------------------------------------------------------------------------------

    def _joints_above(self, link: str) -> set[str]:
        """Names of the actuated joints between the root and ``link``."""
        model = self.model
        joint_id = model.frames[model.getFrameId(link)].parentJoint
        names = set()
        while joint_id > 1:  # 0 is the universe, 1 the floating base
            names.add(model.names[joint_id])
            joint_id = model.parents[joint_id]
        return names

    def joints_above(self, target: int) -> set[str]:
        """Names of the actuated joints that move target number ``target``."""
        return self._joints_above(self.frames[target])

    def _default_free_joints(self) -> tuple[str, ...]:
        driven = set(WALKING_JOINTS)
        for k, weight in enumerate(self.weights):
            if weight > 0:
                driven |= self.joints_above(k)
        return tuple(n for n in self.joint_names if n in driven)

    def _targets_beyond(self, joint: str) -> np.ndarray:
        """Indices of the targets on links that ``joint`` moves."""
        return np.array([k for k in range(len(self.frames))
                         if joint in self.joints_above(k)], dtype=int)

    # -- solving --------------------------------------------------------------------------------

    def solve(self, positions: np.ndarray, valid: np.ndarray, rate: float,
              home: np.ndarray) -> IKSolution:
        """Solve a clip.

        positions: (T, K, 3) robot-scale target positions, m.
        valid: (T, K) bool, False where a target is missing.
        rate: frames per second, Hz.
        home: (25,) canonical joint angles to start from and to hold the joints that stay, rad.
        With ``balance_weight`` > 0 the clip is solved twice: once to find where the feet
        stand, then with the centre of mass held over them (``support_path``).
        """
        solution = self._solve(positions, valid, rate, home)
        if self.options.balance_weight <= 0:
            return solution
        support = support_path(solution.sole_positions, solution.stance, rate,
                               self.options.balance_smoothing)
        height = float(np.mean(self._com_heights(solution)))
        return self._solve(positions, valid, rate, home, com_path(support, rate, height))

    def _solve(self, positions: np.ndarray, valid: np.ndarray, rate: float, home: np.ndarray,
               support: np.ndarray | None = None) -> IKSolution:
        """``solve``, with the centre of mass aimed at the (T, 2) ``support`` path, m, if given."""
        positions = np.asarray(positions, dtype=float)
        valid = np.asarray(valid, dtype=bool) & np.all(np.isfinite(positions), axis=-1)
        n_frames, n_targets = valid.shape
        if positions.shape != (n_frames, n_targets, 3) or n_targets != len(self.frames):
            raise RetargetError(f"targets have shape {positions.shape}, expected "
                                f"(T, {len(self.frames)}, 3) for the frames given")
        used = valid & (self.weights > 0)  # zero-weight targets are measured, not followed
        held = ~used.any(axis=1)
        if held.all():
            raise RetargetError("no frame has any valid target: nothing to retarget")
        stance = np.stack([
            detect_stance(positions[:, self.foot_targets[side]],
                          valid[:, self.foot_targets[side]], rate, self.options.stance_thresholds)
            for side in SIDES], axis=1)
        followed = np.where(valid[..., None], positions, 0.0)  # (T, K, 3) m, 0 where missing
        frame_weights = np.where(used, self.weights, 0.0)  # (T, K)
        steps, parameters = self._steps, self._steps.parameters
        states = np.empty((n_frames, self.model.nq))
        points = np.empty((n_frames, n_targets, 3))
        soles = np.empty((n_frames, 2, 12))
        corners = np.empty((n_frames, 2, 4))
        iterations = np.zeros(n_frames, dtype=int)
        first = int(np.argmax(~held))
        settle_frames = round(self.options.stance_settle * rate)
        locks: list[_FootLock | None] = [None, None]
        self._start(positions[first], used[first], home)
        parameters.balance_weight[0] = self.options.balance_weight if support is not None else 0.0
        parameters.reach[:] = self._free_speed / rate if self.options.velocity_limits else np.inf
        for t in range(first, n_frames):
            if not held[t]:
                parameters.target_positions[:] = followed[t]
                parameters.target_weights[:] = frame_weights[t]
                if support is not None:
                    parameters.com_target[:] = support[t]
                if t > first:  # the posture target and the speed bounds follow the last frames
                    parameters.history[0] = min(2, t - first)
                    parameters.previous[:] = states[t - 1]
                    if t - 2 >= first:
                        parameters.before[:] = states[t - 2]
                budget = (self.options.max_iterations if t > first
                          else self.options.first_frame_iterations)
                iterations[t] = self._solve_frame(stance[t], budget, settle_frames, locks)
            states[t], points[t], soles[t], corners[t] = (steps.q, steps.points, steps.soles,
                                                          steps.corners)
        for measured in (states, points, soles, corners):
            measured[:first] = measured[first]
        residuals = np.where(valid, np.linalg.norm(points - positions, axis=-1), np.nan)
        return IKSolution(self.joint_names, states[:, self._q_index], states[:, :7].copy(),
                          residuals, points, stance, soles[..., :3].copy(), corners,
                          iterations, tuple(self.free_joints), held)

    def _com_heights(self, solution: IKSolution) -> np.ndarray:
        """(T,) height of the robot's centre of mass above the floor in a solution, m."""
        import pinocchio

        data = self.model.createData()
        q = np.zeros((len(solution.q), self.model.nq))
        q[:, :7] = solution.base_pose
        q[:, self._q_index] = solution.q
        return np.array([pinocchio.centerOfMass(self.model, data, state)[2] for state in q])

    def _start(self, targets: np.ndarray, valid: np.ndarray, home: np.ndarray) -> None:
        """Home pose, turned about z and moved so that its target points best fit ``targets``;
        the posture and yaw targets at home."""
        import pinocchio

        steps, parameters = self._steps, self._steps.parameters
        state = pinocchio.neutral(self.model)
        state[self._q_index] = home
        steps.q[:] = state
        home_free = state[self._free_q_index]
        parameters.posture[:] = home_free
        parameters.yaw_home[:] = home_free
        parameters.history[0] = 0  # the first frame: posture at home, bounds at the limits
        parameters.stance_weights[:] = 0.0
        steps.measure()
        yaw, shift = _yaw_fit(steps.points[valid], targets[valid])
        state[:3] = shift
        state[3:7] = [0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)]
        steps.q[:] = state
        steps.measure()  # the soles, for the first frame's level targets

    def _solve_frame(self, stance: np.ndarray, max_steps: int, settle_frames: int,
                     locks: list) -> int:
        """QP steps until converged (or out of budget); returns how many were taken. A foot that
        touches down is locked where the steps put it, then the frame gets another budget."""
        steps, parameters = self._steps, self._steps.parameters
        touching_down = []
        for s, in_stance in enumerate(stance.tolist()):
            if not in_stance:
                locks[s] = None
                parameters.stance_weights[s] = 0.0
            elif locks[s] is None:
                touching_down.append(s)
        self._settle_feet(locks, settle_frames)
        # The level targets: the soles' headings (and pitch) where the last step left them.
        parameters.level_forward[:] = steps.soles[:, 3::3]
        floor = parameters.floor_weights
        floor[:] = 0.0
        budget, taken = max_steps, 0
        tolerance = self.options.tolerance
        while True:
            steps()
            taken += 1
            converged, pushed = steps.status[0] < tolerance, bool(steps.status[1])
            if pushed:  # a corner went below the floor: its height is weighed from now on
                floor[:] = steps.floor_weights
            if touching_down and (converged or taken >= budget):
                for s in touching_down:
                    locks[s] = self._lock_foot(s)
                touching_down = []
                budget = taken + max_steps
            elif pushed:
                continue  # a new floor task needs at least one more step
            elif converged or taken >= budget:
                return taken

    def _lock_foot(self, side: int) -> _FootLock:
        """Hold the sole where it landed, then settle it flat onto the floor (same x, y, yaw).

        Settling over ``stance_settle`` seconds rather than at once keeps the joints within
        their speed limits; a sudden flat lock would make the unlimited floating base jump.
        """
        sole = self._steps.soles[side]
        landed = np.eye(4)
        landed[:3, 3], landed[:3, :3] = sole[:3], sole[3:].reshape(3, 3)
        yaw = np.arctan2(landed[1, 0], landed[0, 0])
        flat = np.eye(4)
        flat[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
        flat[:2, 3] = landed[:2, 3]
        parameters = self._steps.parameters
        parameters.stance_weights[side] = self.options.stance_weight
        parameters.stance_positions[side] = landed[:3, 3]
        parameters.stance_rotations[side] = landed[:3, :3]
        return _FootLock(landed, flat)

    def _settle_feet(self, locks: list, settle_frames: int) -> None:
        """Move each locked foot's target one frame further from its landing pose to flat."""
        import pinocchio

        parameters = self._steps.parameters
        for side, lock in enumerate(locks):
            if lock is None:
                continue
            lock.frames += 1
            if lock.frames > max(1, settle_frames):
                continue  # settled: the target is already the flat pose
            share = min(1.0, lock.frames / max(1, settle_frames))
            turn = pinocchio.log3(lock.flat[:3, :3].T @ lock.landed[:3, :3])
            parameters.stance_rotations[side] = (lock.flat[:3, :3]
                                                 @ pinocchio.exp3((1.0 - share) * turn))
            parameters.stance_positions[side] = [*lock.flat[:2, 3],
                                                 (1.0 - share) * lock.landed[2, 3]]

@dataclass
class _FootLock:
    """A stance lock: the sole pose at landing and the flat pose it settles to (both (4, 4) in
    the world), and the frames since landing."""

    landed: np.ndarray
    flat: np.ndarray
    frames: int = 0


def _yaw_fit(model: np.ndarray, data: np.ndarray) -> tuple[float, np.ndarray]:
    """Rotation about z and translation taking ``model`` (N, 3) points best onto ``data``."""
    if len(model) == 0:
        return 0.0, np.zeros(3)
    model_centre, data_centre = model.mean(axis=0), data.mean(axis=0)
    a, b = model[:, :2] - model_centre[:2], data[:, :2] - data_centre[:2]
    yaw = float(np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]),
                           np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])))
    rotation = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0],
                         [0.0, 0.0, 1.0]])
    return yaw, data_centre - rotation @ model_centre
