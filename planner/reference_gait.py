"""The reference gait: a straight walk planned by placo (LIPM/ZMP preview over footsteps) and
turned into joint angles by placo's kinematics solver on our URDF.

It plays the part of the thesis's hand-coded HOAP-2 gait (Ch. 3–4): the first motion the robot
executes, whose eigenposes and sensor readings start the learning loop. The result is a
``JointTrajectory`` over all 25 joints, from standing (``home_pose``) through a smooth crouch to
the walking height, the walk, and back to standing.

placo 0.10.2 behaviours this module relies on or guards against (see
``../shared/reference/measured-notes.md``):

- the footstep planner silently shrinks steps when the feet, widened by its 1 cm margin, would
  overlap: ``foot_width`` must stay below ``step_width - 0.02``, so it is a separate, narrower
  support width than the real 0.062 m sole (validated in ``GaitParameters``);
- the support polygon is centred on the sole frame: our URDF's ``left_foot``/``right_foot``
  frames sit at the centre of the sole plate, 11 mm ahead of the ankle, so no offset is needed;
- the kinematics solver silently clips joint speed at the URDF limit: every generated gait is
  checked, and one that touched a limit raises ``GaitError``;
- ``HumanoidRobot.get_com_velocity`` assumes 20 joints: it is not used here.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from hoap2_description import (
    JOINT_NAMES,
    SOLE_FRAMES,
    JointTrajectory,
    home_pose,
    load_humanoid_robot,
)
from hoap2_description.configuration import VELOCITY_LIMITS
from hoap2_description.fileio import software_versions
from hoap2_description.joints import LEG_JOINTS
from hoap2_description.trajectory import minimum_jerk_profile
from planner.exceptions import GaitError

# The walk pattern generator's QP grows fast with its timestep count: 10 per single support plans
# 20 steps in 0.1 s, one per 10 ms sample (35-40) takes ~5 s. Its CoM trajectory is a polynomial
# sampled at any rate, so the coarse grid costs nothing downstream; support durations are rounded
# to whole planner timesteps (single_support_duration / 10).
PLANNER_TIMESTEPS_PER_SINGLE_SUPPORT = 10
PREVIEW_TIMESTEPS = 100
"""Planner timesteps the ZMP preview looks ahead (placo's default: ten single supports)."""

INITIAL_POSE_ITERATIONS = 100
"""IK iterations that settle the legs in the initial walking pose (converged well before)."""

FOOT_TRACKING_TOLERANCE = 1e-3
"""m: largest distance allowed between a sole and its planned pose after the IK."""


@dataclass(frozen=True)
class GaitParameters:
    """What shapes the reference walk. SI units; defaults suit HOAP-2 (0.5 m, 7 kg).

    step_length: forward advance of the body per step, m (each foot moves twice that).
    step_width: lateral distance between the two sole centres, m; the default is the hip
        spacing, so the legs stay vertical in the frontal plane.
    n_steps: foot placements, counted as placo counts them: ``n_steps - 1`` forward steps and a
        closing step that brings the trailing foot alongside (20 → 19 × ``step_length``).
    single_support_duration: s on one foot per step.
    double_support_duration: s on both feet between two steps (0 for none).
    startend_double_support_duration: s on both feet before the first and after the last step,
        while the CoM moves over the first support foot and back to the middle.
    com_height: centre-of-mass height while walking, m (standing straight it is 0.286 m).
    foot_lift: swing-foot height, m.
    foot_length: support polygon length for the ZMP, m (the sole plate is 0.094 m).
    foot_width: support polygon width for the ZMP and the footstep overlap check, m; must be
        below ``step_width - 0.02`` (the sole plate is 0.062 m; see the module docstring).
    zmp_margin: distance the planned ZMP keeps from the polygon's edge, m.
    trunk_pitch: trunk pitch while walking, rad (positive leans forward).
    transition_duration: s to crouch from ``home_pose`` to the walking height, and to stand up
        again at the end.
    hold_duration: s standing still at the start and at the end.
    rate: samples per second of the trajectory, Hz (the robot's command rate).
    ik_substeps: kinematics-solver iterations per sample.
    """

    step_length: float = 0.04
    step_width: float = 0.078
    n_steps: int = 20
    single_support_duration: float = 0.4
    double_support_duration: float = 0.15
    startend_double_support_duration: float = 0.7
    com_height: float = 0.25
    foot_lift: float = 0.02
    foot_length: float = 0.094
    foot_width: float = 0.056
    zmp_margin: float = 0.005
    trunk_pitch: float = 0.1
    transition_duration: float = 1.0
    hold_duration: float = 0.5
    rate: float = 100.0
    ik_substeps: int = 4

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if (isinstance(value, bool) or not isinstance(value, int | float)
                    or not math.isfinite(value)):
                raise GaitError(f"GaitParameters.{f.name} is {value!r}, expected a finite number")
        positive = ("step_width", "single_support_duration", "com_height", "foot_lift",
                    "foot_length", "foot_width", "rate")
        for name in positive:
            if getattr(self, name) <= 0:
                raise GaitError(f"GaitParameters.{name} is {getattr(self, name)}, expected > 0")
        non_negative = ("double_support_duration", "startend_double_support_duration",
                        "zmp_margin", "transition_duration", "hold_duration")
        for name in non_negative:
            if getattr(self, name) < 0:
                raise GaitError(f"GaitParameters.{name} is {getattr(self, name)}, expected >= 0")
        if not (isinstance(self.n_steps, int) and self.n_steps >= 2):
            raise GaitError(f"GaitParameters.n_steps is {self.n_steps!r}, expected an int >= 2 "
                            "(at least one forward step and the closing step)")
        if not (isinstance(self.ik_substeps, int) and self.ik_substeps >= 1):
            raise GaitError(f"GaitParameters.ik_substeps is {self.ik_substeps!r}, "
                            "expected an int >= 1")
        if self.foot_width >= self.step_width - 0.02:
            raise GaitError(
                f"GaitParameters.foot_width is {self.foot_width} m, expected below step_width "
                f"- 0.02 = {self.step_width - 0.02:.3f} m: placo's footstep planner would "
                "silently shrink the steps to avoid an overlap of the feet")
        if 2 * self.zmp_margin >= min(self.foot_width, self.foot_length):
            raise GaitError(f"GaitParameters.zmp_margin is {self.zmp_margin} m, which leaves no "
                            "support polygon")

    @property
    def planned_distance(self) -> float:
        """m the body advances on the plan: ``(n_steps - 1) × step_length``."""
        return (self.n_steps - 1) * self.step_length

    def humanoid_parameters(self):
        """The equivalent ``placo.HumanoidParameters``."""
        import placo

        hp = placo.HumanoidParameters()
        hp.single_support_duration = self.single_support_duration
        hp.single_support_timesteps = PLANNER_TIMESTEPS_PER_SINGLE_SUPPORT
        hp.double_support_ratio = self.double_support_duration / self.single_support_duration
        hp.startend_double_support_ratio = (self.startend_double_support_duration
                                            / self.single_support_duration)
        hp.planned_timesteps = PREVIEW_TIMESTEPS
        hp.walk_com_height = self.com_height
        hp.walk_foot_height = self.foot_lift
        hp.walk_trunk_pitch = self.trunk_pitch
        hp.walk_foot_rise_ratio = 0.2
        hp.foot_length = self.foot_length
        hp.foot_width = self.foot_width
        hp.feet_spacing = self.step_width
        hp.zmp_margin = self.zmp_margin
        hp.foot_zmp_target_x = 0.0
        hp.foot_zmp_target_y = 0.0
        # Let the requested step through the planner's clipping untouched. The lateral and yaw
        # bounds are unused by a straight walk, but zero makes the clipping ellipsoid degenerate
        # and the CoM planning fail.
        hp.walk_max_dx_forward = max(abs(self.step_length), 1e-3) * 1.01
        hp.walk_max_dx_backward = max(abs(self.step_length), 1e-3) * 1.01
        hp.walk_max_dy = 0.02
        hp.walk_max_dtheta = 0.2
        return hp


def generate_reference_gait(parameters: GaitParameters | None = None) -> JointTrajectory:
    """Plan and solve the straight walk: a (T, 25) ``JointTrajectory`` at ``parameters.rate``.

    ``base_pose`` is the IK's ``trunk`` pose; the world frame has the soles centred on the
    origin at the start, x forward, soles on z = 0. ``metadata`` holds the parameters, software
    versions, the phase times, the planned footsteps and the peak joint speed.
    Raises ``GaitError`` when the IK cannot follow the plan (speed limit or foot tracking).
    """
    p = parameters or GaitParameters()
    dt = 1.0 / p.rate
    home = home_pose()
    robot, solver, tasks = _robot_in_walking_pose(p, home)
    footsteps, plan = _plan(p, robot)
    walk_q, walk_base, foot_error = _solve_walk(robot, solver, tasks, plan, dt, p.ik_substeps)
    start = _blend(robot, home, walk_q[0], walk_base[0], p, rising=False)
    end = _blend(robot, walk_q[-1], home, walk_base[-1], p, rising=True)
    q = np.vstack([start[0], walk_q, end[0]])
    base = np.vstack([start[1], walk_base, end[1]])

    speed = np.abs(np.diff(q, axis=0)) * p.rate
    peak_frame, peak_joint = np.unravel_index(np.argmax(speed / VELOCITY_LIMITS), speed.shape)
    peak = float(speed[peak_frame, peak_joint])
    if peak >= 0.999 * VELOCITY_LIMITS[peak_joint]:
        raise GaitError(
            f"joint '{JOINT_NAMES[peak_joint]}' reaches its speed limit "
            f"{VELOCITY_LIMITS[peak_joint]} rad/s at t = {peak_frame * dt:.2f} s: the IK clipped "
            "it and the walk no longer follows the plan; lengthen the support durations or the "
            "transition, or shorten the steps")
    if foot_error > FOOT_TRACKING_TOLERANCE:
        raise GaitError(f"the IK left a sole {foot_error * 1e3:.1f} mm from its planned pose "
                        "(out of reach or at a joint limit): lower com_height or shorten the "
                        "steps")
    walk_start = len(start[0]) * dt
    metadata = {
        "generator": "planner.reference_gait",
        "parameters": asdict(p),
        "software_versions": software_versions(),
        "walk_start_time": walk_start,
        "walk_end_time": walk_start + (len(walk_q) - 1) * dt,
        "forward_steps": p.n_steps - 1,
        "planned_distance": p.planned_distance,
        "footsteps": [[float(f.frame[0, 3]), float(f.frame[1, 3]), str(f.side)]
                      for f in footsteps],
        "peak_joint_speed": peak,
        "peak_joint_speed_joint": JOINT_NAMES[peak_joint],
        "max_foot_tracking_error": foot_error,
    }
    return JointTrajectory(JOINT_NAMES, p.rate, q, base, metadata=metadata)


def _robot_in_walking_pose(p: GaitParameters, home: np.ndarray):
    """placo robot, kinematics solver and walk tasks, the robot in the first walking pose: soles
    ``step_width`` apart around the origin, CoM at ``com_height`` between them."""
    import placo

    robot = load_humanoid_robot()
    _set_joints(robot, home)
    solver = placo.KinematicsSolver(robot)
    solver.enable_joint_limits(True)
    solver.enable_velocity_limits(True)
    solver.dt = 1.0 / (p.rate * p.ik_substeps)
    # Only the legs walk; arms, waist, head and grippers hold the home pose exactly.
    upper_body = [name for name in JOINT_NAMES if name not in LEG_JOINTS]
    for name in upper_body:
        solver.mask_dof(name)
    tasks = placo.WalkTasks()
    tasks.initialize_tasks(solver, robot)
    T_world_left = np.eye(4)
    T_world_left[1, 3] = p.step_width / 2
    tasks.reach_initial_pose(T_world_left, p.step_width, p.com_height, p.trunk_pitch)
    # reach_initial_pose moves the masked joints too: put them back and let the legs converge
    # on the same targets.
    for name in upper_body:
        robot.set_joint(name, home[JOINT_NAMES.index(name)])
    for _ in range(INITIAL_POSE_ITERATIONS):
        robot.update_kinematics()
        solver.solve(True)
    robot.update_kinematics()
    return robot, solver, tasks


def _plan(p: GaitParameters, robot):
    """placo's footsteps from the robot's soles, and the walk pattern generator's trajectory."""
    import placo

    hp = p.humanoid_parameters()
    footsteps_planner = placo.FootstepsPlannerRepetitive(hp)
    footsteps_planner.configure(p.step_length, 0.0, 0.0, p.n_steps)
    footsteps = footsteps_planner.plan(placo.HumanoidRobot_Side.left,
                                       placo.flatten_on_floor(robot.get_T_world_left()),
                                       placo.flatten_on_floor(robot.get_T_world_right()))
    advance = footsteps[-1].frame[0, 3] - footsteps[0].frame[0, 3]
    if abs(advance - p.planned_distance) > 1e-4:
        raise GaitError(f"placo's footstep planner advanced {advance:.4f} m instead of "
                        f"{p.planned_distance:.4f} m: it clipped the steps")
    supports = placo.FootstepsPlanner.make_supports(footsteps, 0.0, True,
                                                    hp.has_double_support(), True)
    return footsteps, placo.WalkPatternGenerator(robot, hp).plan(supports, robot.com_world(), 0.0)


def _solve_walk(robot, solver, tasks, plan, dt: float, substeps: int):
    """Follow ``plan`` with the IK: (T, 25) joints, (T, 7) trunk poses, worst sole error (m)."""
    n_frames = math.floor(plan.t_end / dt + 1e-9) + 1
    q = np.empty((n_frames, len(JOINT_NAMES)))
    base = np.empty((n_frames, 7))
    worst = 0.0
    for k in range(n_frames):
        t = k * dt
        tasks.update_tasks_from_trajectory(plan, t)
        for _ in range(substeps):
            robot.update_kinematics()
            solver.solve(True)
        if not plan.support_is_both(t):
            robot.update_support_side(str(plan.support_side(t)))
            robot.ensure_on_floor()
        robot.update_kinematics()
        for planned, reached in ((plan.get_T_world_left(t), robot.get_T_world_left()),
                                 (plan.get_T_world_right(t), robot.get_T_world_right())):
            worst = max(worst, float(np.linalg.norm(planned[:3, 3] - reached[:3, 3])))
        q[k] = [robot.get_joint(name) for name in JOINT_NAMES]
        base[k] = robot.state.q[:7]
    return q, base, worst


def _blend(robot, q_from: np.ndarray, q_to: np.ndarray, base_anchor: np.ndarray,
           p: GaitParameters, rising: bool):
    """Standing phase: a hold and a smooth joint-space blend between two double-support poses.

    Both poses have flat, symmetric legs, so the soles stay where they are; the trunk pose of
    each frame is found by pinning the left sole to where it is in the walking pose whose
    trunk pose is ``base_anchor``. Returns (T, 25) joints and (T, 7) trunk poses, in time order
    (hold first when crouching, last when rising).
    """
    n_blend = round(p.transition_duration * p.rate)
    n_hold = round(p.hold_duration * p.rate)
    blend = q_from + minimum_jerk_profile(n_blend)[:, None] * (q_to - q_from)
    hold = np.tile(q_to if rising else q_from, (n_hold, 1))
    q = np.vstack([blend, hold]) if rising else np.vstack([hold, blend])

    _set_configuration(robot, base_anchor, q_from if rising else q_to)
    T_world_sole = robot.get_T_world_frame(SOLE_FRAMES["left"])
    base = np.empty((len(q), 7))
    for k, qk in enumerate(q):
        _set_joints(robot, qk)
        robot.set_T_world_frame(SOLE_FRAMES["left"], T_world_sole)
        robot.update_kinematics()
        base[k] = robot.state.q[:7]
    return q, base


def _set_joints(robot, q: np.ndarray) -> None:
    for name, value in zip(JOINT_NAMES, q, strict=True):
        robot.set_joint(name, value)
    robot.update_kinematics()


def _set_configuration(robot, base: np.ndarray, q: np.ndarray) -> None:
    state_q = robot.state.q.copy()
    state_q[:7] = base
    robot.state.q = state_q
    _set_joints(robot, q)
