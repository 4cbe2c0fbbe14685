"""Marker inverse kinematics on placo: robot-scale target points → HOAP-2 joint angles, per frame.

Each target is a point fixed on a robot link (a frame name and an offset in that frame); the
solver moves the floating base and the free joints so that the points follow their targets in
the weighted least-squares sense, one frame at a time, warm-started from the previous frame:

- joint position limits are hard constraints of every QP step;
- joint speed limits are hard too: before each frame the position bounds are narrowed to what the
  servos can reach from the previous frame in one frame period;
- a weak joint-space task pulls toward the previous frames moved on at constant speed
  (regularisation: it damps jitter without making smooth motion lag);
- a foot in stance (detected from the data, see ``stance``) is locked where it touched down and
  settled flat onto the floor; a sole corner that would go below the floor is pushed back onto
  it (an active set of z-only tasks, re-solved until no corner is below); soles are kept level
  across, which the centre-line foot targets leave free;
- the waist, neck and grippers stay at home unless a target lies beyond them.

Targets are solved at robot scale, weighted so that the human-scale error is what is minimised;
what cannot be followed is left as a residual, reported per target and frame (see ``quality``).
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from hoap2_description.configuration import LOWER_LIMITS, UPPER_LIMITS, VELOCITY_LIMITS
from hoap2_description.geometry import SOLE_SIZE
from hoap2_description.joints import JOINT_NAMES, LEG_JOINTS, WALKING_JOINTS
from hoap2_description.models import URDF_PATH
from hoap2_description.poses import SIDES, SOLE_FRAMES
from hoap2_description.support import com_path, support_path
from retarget.exceptions import RetargetError
from retarget.stance import StanceThresholds, detect_stance

YAW_JOINTS = tuple(f"{side}_{joint}" for side in SIDES for joint in ("hip_yaw", "arm_yaw"))
"""The joints ``IKOptions.yaw_weight`` holds toward home."""
ANKLE_ROLL_JOINTS = {side: f"{side}_ankle_roll" for side in SIDES}
_TARGET_LINK = "retarget_target_{}"
_CORNER_LINK = "retarget_{}_sole_corner_{}"
SOLE_CORNERS = np.array([[sx * SOLE_SIZE[0] / 2, sy * SOLE_SIZE[1] / 2, 0.0]
                         for sx in (1, -1) for sy in (1, -1)])
"""(4, 3) sole corners in the sole frame, m."""
_SOLE_HALF = (SOLE_SIZE[0] / 2, SOLE_SIZE[1] / 2)
_CORNERS_LIST = SOLE_CORNERS.tolist()
_ORIGIN = np.zeros(3)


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
    damping: placo regularisation of each step.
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
    stance_weight, floor_weight: weights of the stance-foot lock and of the floor tasks. At
        1000 the skeleton presets' waist target (which pulls the trunk) let the locked foot
        slide up to 4.9 mm/s; 3000 holds it under 1.7 mm/s for +0.05 mm of lower-body RMS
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


def urdf_with_points(urdf_text: str, points: dict[str, tuple[str, np.ndarray]]) -> str:
    """URDF text with one massless link per named point, fixed to its parent link at an offset.

    points: link name -> (parent link name, (3,) offset in the parent frame, m). A parent that is
    not a link of the URDF raises ``RetargetError`` naming it.
    """
    robot = ET.fromstring(urdf_text)
    links = {link.get("name") for link in robot.iter("link")}
    for name, (parent, offset) in points.items():
        if parent not in links:
            raise RetargetError(f"target frame '{parent}' is not a link of the robot; "
                                f"expected one of {', '.join(sorted(links))}")
        ET.SubElement(robot, "link", name=name)
        joint = ET.SubElement(robot, "joint", name=f"{name}_joint", type="fixed")
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=name)
        ET.SubElement(joint, "origin", xyz=" ".join(f"{v:.9g}" for v in offset), rpy="0 0 0")
    return ET.tostring(robot, encoding="unicode")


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
        import placo

        self.frames = tuple(frames)
        self.offsets = np.asarray(offsets, dtype=float).reshape(len(self.frames), 3)
        self.weights = np.asarray(weights, dtype=float).reshape(len(self.frames))
        if error_scale is not None:
            scale = np.nan_to_num(np.asarray(error_scale, dtype=float), nan=1.0)
            self.weights = self.weights * (scale / np.median(scale)) ** 2
        self.options = options = options or IKOptions()
        points = {_TARGET_LINK.format(k): (frame, offset)
                  for k, (frame, offset) in enumerate(zip(self.frames, self.offsets, strict=True))}
        for side in SIDES:
            for c, corner in enumerate(SOLE_CORNERS):
                points[_CORNER_LINK.format(side, c)] = (SOLE_FRAMES[side], corner)
        self._urdf_text = urdf_with_points(Path(urdf_path).read_text(), points)
        self.robot = placo.RobotWrapper(str(urdf_path), placo.Flags.ignore_collisions,
                                        self._urdf_text)
        self.joint_names = JOINT_NAMES
        self._q_index = np.array([self.robot.get_joint_offset(n) for n in self.joint_names])
        self._lower, self._upper, self._speed = LOWER_LIMITS, UPPER_LIMITS, VELOCITY_LIMITS
        self.free_joints = options.free_joints or self._default_free_joints()
        unknown = sorted(set(self.free_joints) - set(self.joint_names))
        if unknown:
            raise RetargetError(f"free_joints has unknown joint(s) {', '.join(unknown)}")
        self._free = np.array([n in self.free_joints for n in self.joint_names])
        self._free_names = [n for n in self.joint_names if n in self.free_joints]
        self._free_q_index = self._q_index[self._free]
        self._free_lower, self._free_upper = self._lower[self._free], self._upper[self._free]
        model = self.robot.model
        self._model_lower, self._model_upper = (model.lowerPositionLimit.copy(),
                                                model.upperPositionLimit.copy())
        self._model_lower[self._q_index] = self._lower
        self._model_upper[self._q_index] = self._upper
        self._reach = np.full(model.nq, np.inf)  # (nq,) rad/s a joint may move: free joints only
        self._reach[self._free_q_index] = self._speed[self._free]
        legs = set(LEG_JOINTS)
        self.lower_body = np.array([self.joints_above(k) <= legs for k in range(len(self.frames))])
        """(K,) bool: targets on the pelvis or the legs."""
        self.weights = np.where(self.lower_body, self.weights,
                                self.weights * options.upper_body_weight)
        self.foot_targets = {side: self._targets_beyond(ANKLE_ROLL_JOINTS[side]) for side in SIDES}
        self._build_solver()

    # -- set-up ---------------------------------------------------------------------------------

    def _joints_above(self, link: str) -> set[str]:
        """Names of the actuated joints between the root and ``link``."""
        model = self.robot.model
        joint_id = model.frames[model.getFrameId(link)].parentJoint
        names = set()
        while joint_id > 1:  # 0 is the universe, 1 the floating base
            names.add(model.names[joint_id])
            joint_id = model.parents[joint_id]
        return names

    def joints_above(self, target: int) -> set[str]:
        """Names of the actuated joints that move target number ``target``."""
        return self._joints_above(_TARGET_LINK.format(target))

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

    def _build_solver(self) -> None:
        import placo

        solver = placo.KinematicsSolver(self.robot)
        solver.enable_joint_limits(True)
        # Speed limits are applied as per-frame position bounds (see ``_bound_joint_speeds``),
        # which hold over all the QP steps of a frame, not per step as placo's would.
        solver.enable_velocity_limits(False)
        for name, free in zip(self.joint_names, self._free, strict=True):
            if not free:
                solver.mask_dof(name)
        # Tasks that come and go (missing targets, stance locks, floor contacts) are added and
        # removed rather than weighted 0: placo builds every task's Jacobian at each step.
        # A removed task is freed by placo, so it is never reused.
        self.target_tasks: list = [None] * len(self.frames)
        self.stance_tasks: dict = dict.fromkeys(SIDES)
        self.floor_tasks: dict = {}
        self._floor_task_names = {(side, c): (_CORNER_LINK.format(side, c), f"{side}_floor_{c}")
                                  for side in SIDES for c in range(len(SOLE_CORNERS))}
        self.level_tasks = {}
        for side in SIDES:
            task = solver.add_orientation_task(SOLE_FRAMES[side], np.eye(3))
            task.mask.set_axises("x", "local")  # roll only: pitch and yaw follow the targets
            task.configure(f"{side}_level", "soft", self.options.level_weight)
            self.level_tasks[side] = task
        self.pitch_level_tasks = {}
        if self.options.pitch_level_weight > 0:
            for side in SIDES:
                task = solver.add_orientation_task(SOLE_FRAMES[side], np.eye(3))
                task.mask.set_axises("y", "local")
                task.configure(f"{side}_pitch_level", "soft", self.options.pitch_level_weight)
                self.pitch_level_tasks[side] = task
        self.yaw_task = None
        if self.options.yaw_weight > 0:
            self.yaw_task = solver.add_joints_task()
            self.yaw_task.configure("yaw", "soft", self.options.yaw_weight)
        self.balance_task = None
        self.posture_task = solver.add_joints_task()
        self.posture_task.configure("posture", "soft", self.options.posture_weight)
        solver.add_regularization_task(self.options.damping)
        self.solver = solver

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
        """``solve``, with the CoM task aimed at the (T, 2) ``support`` path, m, if given."""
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
        states = np.empty((n_frames, self.robot.model.nq))
        iterations = np.zeros(n_frames, dtype=int)
        first = int(np.argmax(~held))
        settle_frames = round(self.options.stance_settle * rate)
        self._start(positions[first], used[first], home)
        if support is not None:
            com_targets = np.column_stack([support, np.zeros(n_frames)])
            self.balance_task = self.solver.add_com_task(np.zeros(3))
            self.balance_task.mask.set_axises("xy")
            self.balance_task.configure("balance", "soft", self.options.balance_weight)
        try:
            for t in range(first, n_frames):
                if not held[t]:
                    self._set_targets(positions[t], used[t])
                    if support is not None:
                        self.balance_task.target_world = com_targets[t]
                    if t > first:
                        self._regularise(states[max(first, t - 2):t])
                        self._bound_joint_speeds(states[t - 1], 1.0 / rate)
                    budget = (self.options.max_iterations if t > first
                              else self.options.first_frame_iterations)
                    iterations[t] = self._solve_frame(stance[t], budget, settle_frames)
                states[t] = self.robot.state.q
        finally:
            self._reset_tasks()
        states[:first] = states[first]  # frames before the first valid one take its pose
        points, soles, corners = self._measure(states)
        residuals = np.where(valid, np.linalg.norm(points - positions, axis=-1), np.nan)
        return IKSolution(self.joint_names, states[:, self._q_index], states[:, :7].copy(),
                          residuals, points, stance, soles, corners, iterations,
                          tuple(self.free_joints), held)

    def _measure(self, states: np.ndarray):
        """Target points (T, K, 3), sole positions (T, 2, 3) and corner heights (T, 2, 4)."""
        import pinocchio

        model, data = self._pinocchio
        target_ids = [model.getFrameId(_TARGET_LINK.format(k)) for k in range(len(self.frames))]
        sole_ids = [model.getFrameId(SOLE_FRAMES[side]) for side in SIDES]
        points = np.empty((len(states), len(self.frames), 3))
        soles = np.empty((len(states), 2, 3))
        sole_z_rows = np.empty((len(states), 2, 3))  # third row of each sole's rotation
        place = pinocchio.updateFramePlacement  # only the frames measured, not all of them
        for t, q in enumerate(states):
            pinocchio.forwardKinematics(model, data, q)
            points[t] = [place(model, data, i).translation for i in target_ids]
            for s, i in enumerate(sole_ids):
                pose = place(model, data, i)
                soles[t, s] = pose.translation
                sole_z_rows[t, s] = pose.rotation[2]
        corners = sole_z_rows @ SOLE_CORNERS.T + soles[..., 2:]
        return points, soles, corners

    def _com_heights(self, solution: IKSolution) -> np.ndarray:
        """(T,) height of the robot's centre of mass above the floor in a solution, m."""
        import pinocchio

        model, data = self._pinocchio
        q = np.zeros((len(solution.q), model.nq))
        q[:, :7] = solution.base_pose
        q[:, self._q_index] = solution.q
        return np.array([pinocchio.centerOfMass(model, data, state)[2] for state in q])

    @functools.cached_property
    def _pinocchio(self):
        import pinocchio

        model = pinocchio.buildModelFromXML(self._urdf_text, pinocchio.JointModelFreeFlyer())
        return model, model.createData()

    def _start(self, targets: np.ndarray, valid: np.ndarray, home: np.ndarray) -> None:
        """Home pose, turned about z and moved so that its target points best fit ``targets``."""
        robot = self.robot
        robot.reset()
        self._restore_joint_limits()
        state_q = robot.state.q
        state_q[self._q_index] = home
        robot.state.q = state_q
        robot.update_kinematics()
        model_points = np.array([self._position(_TARGET_LINK.format(k))
                                 for k in np.flatnonzero(valid)])
        yaw, shift = _yaw_fit(model_points, targets[valid])
        state_q[:3] = shift
        state_q[3:7] = [0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)]
        robot.state.q = state_q
        robot.update_kinematics()
        self.posture_task.set_joints(dict(zip(self.joint_names, home, strict=True)))
        if self.yaw_task is not None:
            self.yaw_task.set_joints({name: float(angle) for name, angle, free
                                      in zip(self.joint_names, home, self._free, strict=True)
                                      if free and name in YAW_JOINTS})

    def _position(self, frame: str) -> np.ndarray:
        return self.robot.get_T_world_frame(frame)[:3, 3]

    def _set_targets(self, targets: np.ndarray, valid: np.ndarray) -> None:
        """Point the target tasks at this frame's targets; drop the missing ones."""
        for k, (task, seen) in enumerate(zip(self.target_tasks, valid.tolist(), strict=True)):
            if seen:
                if task is None:
                    task = self.solver.add_position_task(_TARGET_LINK.format(k), targets[k])
                    task.configure(f"target_{k}", "soft", float(self.weights[k]))
                    self.target_tasks[k] = task
                else:
                    task.target_world = targets[k]
            elif task is not None:
                self.solver.remove_task(task)
                self.target_tasks[k] = None

    def _regularise(self, previous_states: np.ndarray) -> None:
        """Pull toward the previous frame moved on at its own speed (a constant-velocity guess):
        this damps jitter (accelerations) without making smooth motion lag, as a pull toward
        the previous frame itself would. previous_states: (1 or 2, nq), oldest first."""
        recent = previous_states[:, self._free_q_index]
        guess = recent[-1] if len(recent) == 1 else 2.0 * recent[-1] - recent[-2]
        guess = np.clip(guess, self._free_lower, self._free_upper)
        # Masked joints do not move, so only the free joints' targets matter.
        self.posture_task.set_joints(dict(zip(self._free_names, guess.tolist(), strict=True)))

    def _bound_joint_speeds(self, previous_state: np.ndarray, period: float) -> None:
        """Position bounds for this frame: the joint limits, narrowed to one period of speed.

        Written into the model's (nq,) limit vectors, which placo reads, in one assignment each
        rather than one ``set_joint_limits`` call per joint; masked joints (infinite reach) and
        the floating base's entries (unused) keep their limits."""
        if not self.options.velocity_limits:
            return
        reach = self._reach * period
        model = self.robot.model
        model.lowerPositionLimit = np.maximum(
            self._model_lower, np.minimum(previous_state, self._model_upper) - reach)
        model.upperPositionLimit = np.minimum(
            self._model_upper, np.maximum(previous_state, self._model_lower) + reach)

    def _restore_joint_limits(self) -> None:
        model = self.robot.model
        model.lowerPositionLimit, model.upperPositionLimit = self._model_lower, self._model_upper

    def _reset_tasks(self) -> None:
        """Remove every per-frame task, so that the next clip starts clean."""
        for k, task in enumerate(self.target_tasks):
            if task is not None:
                self.solver.remove_task(task)
                self.target_tasks[k] = None
        for side in SIDES:
            self._release_foot(side)
        self._clear_floor()
        if self.balance_task is not None:
            self.solver.remove_task(self.balance_task)
            self.balance_task = None
        self._restore_joint_limits()

    def _solve_frame(self, stance: np.ndarray, max_steps: int, settle_frames: int) -> int:
        """QP steps until converged (or out of budget); returns how many were taken."""
        stance = stance.tolist()
        for side, in_stance in zip(SIDES, stance, strict=True):
            if not in_stance:
                self._release_foot(side)
        self._settle_feet(settle_frames)
        self._level_feet()
        touching_down = [side for side, in_stance in zip(SIDES, stance, strict=True)
                         if in_stance and self.stance_tasks[side] is None]
        self._clear_floor()
        budget, steps = max_steps, 0
        # The kinematics are up to date here: ``_start`` and every step end by updating them.
        while True:
            step = self.solver.solve(True)
            steps += 1
            self.robot.update_kinematics()
            pushed = self._push_corners_up()
            converged = abs(step).max() < self.options.tolerance
            if touching_down and (converged or steps >= budget):
                for side in touching_down:
                    self._lock_foot(side)
                touching_down = []
                budget = steps + max_steps
            elif pushed:
                continue  # a new floor task needs at least one more step
            elif converged or steps >= budget:
                return steps

    def _level_feet(self) -> None:
        """Aim each level task at its sole's present heading and pitch with zero roll."""
        for side, task in self.level_tasks.items():
            fx, fy, fz = self.robot.get_T_world_frame(SOLE_FRAMES[side])[:3, 0].tolist()
            # across = z × forward, normalised: horizontal; up = forward × across.
            norm = max(math.hypot(fx, fy), 1e-9)
            ax, ay = -fy / norm, fx / norm
            task.R_world_frame = np.array([[fx, ax, -fz * ay],
                                           [fy, ay, fz * ax],
                                           [fz, 0.0, fx * ay - fy * ax]])
            if side in self.pitch_level_tasks:
                self.pitch_level_tasks[side].R_world_frame = np.array(
                    [[ay, ax, 0.0], [-ax, ay, 0.0], [0.0, 0.0, 1.0]])  # heading only

    def _push_corners_up(self) -> bool:
        """Add a floor task for every sole corner below the floor; True if any was added."""
        pushed = False
        for side in SIDES:
            tilt_x, tilt_y, _, height = self.robot.get_T_world_frame(SOLE_FRAMES[side])[2].tolist()
            if height - abs(tilt_x) * _SOLE_HALF[0] - abs(tilt_y) * _SOLE_HALF[1] >= 0.0:
                continue  # the lowest corner is on or above the floor
            for c, (corner_x, corner_y, _) in enumerate(_CORNERS_LIST):
                if (corner_x * tilt_x + corner_y * tilt_y + height < 0.0
                        and (side, c) not in self.floor_tasks):
                    frame, name = self._floor_task_names[side, c]
                    task = self.solver.add_position_task(frame, _ORIGIN)
                    task.mask.set_axises("z")
                    task.configure(name, "soft", self.options.floor_weight)
                    self.floor_tasks[side, c] = task
                    pushed = True
        return pushed

    def _clear_floor(self) -> None:
        for task in self.floor_tasks.values():
            self.solver.remove_task(task)
        self.floor_tasks = {}

    def _lock_foot(self, side: str) -> None:
        """Hold the sole where it landed, then settle it flat onto the floor (same x, y, yaw).

        Settling over ``stance_settle`` seconds rather than at once keeps the joints within
        their speed limits; a sudden flat lock would make the unlimited floating base jump.
        """
        landed = self.robot.get_T_world_frame(SOLE_FRAMES[side])
        yaw = np.arctan2(landed[1, 0], landed[0, 0])
        flat = np.eye(4)
        flat[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
        flat[:2, 3] = landed[:2, 3]
        task = self.solver.add_frame_task(SOLE_FRAMES[side], landed)
        weight = self.options.stance_weight
        task.configure(f"{side}_stance", "soft", weight, weight)
        self.stance_tasks[side] = _FootLock(task, landed, flat)

    def _settle_feet(self, settle_frames: int) -> None:
        """Move each locked foot's target one frame further from its landing pose to flat."""
        import pinocchio

        for lock in self.stance_tasks.values():
            if lock is None:
                continue
            lock.frames += 1
            if lock.frames > max(1, settle_frames):
                continue  # settled: the target is already the flat pose
            share = min(1.0, lock.frames / max(1, settle_frames))
            target = lock.flat.copy()
            turn = pinocchio.log3(lock.flat[:3, :3].T @ lock.landed[:3, :3])
            target[:3, :3] = lock.flat[:3, :3] @ pinocchio.exp3((1.0 - share) * turn)
            target[2, 3] = (1.0 - share) * lock.landed[2, 3]
            lock.task.T_world_frame = target

    def _release_foot(self, side: str) -> None:
        lock = self.stance_tasks[side]
        if lock is not None:
            self.solver.remove_task(lock.task.position())
            self.solver.remove_task(lock.task.orientation())
            self.stance_tasks[side] = None


@dataclass
class _FootLock:
    """A stance lock: its frame task, the sole pose at landing and the flat pose it settles to
    (both (4, 4) in the world), and the frames since landing."""

    task: object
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
