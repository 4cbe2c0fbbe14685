"""One Gauss–Newton step of the marker IK, as one compiled function (casadi → C, daqp's QP).

``IKStep(model, target_frames, free_joints, urdf_text)`` builds, from a Pinocchio model of the
robot (a floating base and revolute joints), the forward kinematics of the target points, the
soles, their corners and the centre of mass as a casadi SX graph, their Jacobians in the tangent
space (the base's 6 local velocities, then the free joints) and one damped Gauss–Newton step,
a dense QP solved by daqp (casadi's ``conic`` plugin):

    min ½ Σ_rows (J dv + r)² + ½ Σ_free [w_posture (q + dq − posture)² + w_yaw (q + dq − home)²]
        + ½ damping |dv|²
    s.t. lower ≤ q + dq ≤ upper   (the free joints' limits, narrowed by the speed limit)

(posture: on the first frame a given one, then the previous frames moved on at constant speed;
lower, upper: the limits narrowed to one frame's reach from the previous frame)

with the rows: each target point's 3 coordinates, each locked stance foot's position, the sole
corners' heights and the centre of mass's x, y (with their geometric Jacobians: the base's
twist, each joint's axis × lever), and the orientation rows of each sole, its level targets
(roll; pitch) and its stance lock: an error log3(R_target Rᵀ) and the sole's angular velocity
Jacobian (as placo's orientation tasks; the level rows along one axis of the target frame),
each row times the square root of its weight.
Weights, targets and bounds are parameters, so one compiled function serves every option and
clip of a target layout. The step's C code is
compiled with the system's C compiler against the daqp library casadi ships, cached under the
user's cache directory (``cache_dir``) keyed by a hash of the model, the layout, casadi's and
Pinocchio's versions and this module's source, and called through ctypes without copies; without a
compiler it runs in casadi's virtual machine (same results, slower).

Input: ``q`` (nq,) Pinocchio configuration (base x, y, z m, quaternion x, y, z, w, joints rad)
and the parameters (``StepParameters``). Output, at the new ``q``: ``status`` (the step's
largest coordinate, rad or m; whether a sole corner newly went below the floor), ``points``
(K, 3) m, ``soles`` (2, 12): each sole frame's position (m) and rotation matrix (row-major),
``corners`` (2, 4) the sole corners' heights, m, and the floor weights with those corners'.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hoap2_description.fileio import software_versions
from hoap2_description.geometry import SOLE_SIZE
from hoap2_description.poses import SIDES, SOLE_FRAMES

_log = logging.getLogger(__name__)

SOLE_CORNERS = np.array([[sx * SOLE_SIZE[0] / 2, sy * SOLE_SIZE[1] / 2, 0.0]
                         for sx in (1, -1) for sy in (1, -1)])
"""(4, 3) sole corners in the sole frame, m."""
FUNCTION_NAME = "retarget_ik_step"
CACHE_ENV = "HOAP2_CACHE_DIR"
"""Environment variable naming the cache directory (default: ``$XDG_CACHE_HOME`` or ~/.cache,
then ``hoap2-eigenpose/retarget-ik``)."""
CACHE_MAX_AGE_S = 30 * 24 * 3600.0
"""A cached step unused for this long (s) is deleted when another is compiled: each version of
this module and each marker layout has its own, and the old ones are never loaded again."""
_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}


class StepParameters:
    """The parameter vector of the compiled step and named views into it.

    target_positions (K, 3) m, target_offsets (K, 3) m (each point in its link frame),
    target_weights (K,) (0: not followed this frame); for the F free joints: limits_lower,
    limits_upper (F,) rad, reach (F,) rad a joint may move in one frame (inf: no speed limit),
    history (how many of previous, before, the (nq,) configurations one and two frames back,
    are set: 0 on the first frame), posture (F,) rad the posture target on the first frame (after
    it: the previous frames moved on at constant speed) and posture_weight, yaw_home (F,) rad
    and yaw_weights (F,); level_weight, pitch_level_weight and level_forward (2, 3) each sole's
    forward axis at the frame's start (the level targets keep its heading, and for the roll its
    pitch), stance_weights (2,),
    stance_positions (2, 3) m, stance_rotations (2, 3, 3), floor_weights (2, 4) (per sole
    corner: weight of its height, 0 for none yet) and floor_weight (the weight a corner below
    the floor gets), com_target (2,) m, balance_weight, damping.
    """

    def __init__(self, n_targets: int, n_free: int, nq: int):
        shapes = {
            "target_positions": (n_targets, 3), "target_offsets": (n_targets, 3),
            "target_weights": (n_targets,), "limits_lower": (n_free,),
            "limits_upper": (n_free,), "reach": (n_free,), "history": (), "previous": (nq,),
            "before": (nq,), "posture": (n_free,), "posture_weight": (), "yaw_home": (n_free,),
            "yaw_weights": (n_free,), "level_weight": (), "pitch_level_weight": (),
            "level_forward": (2, 3),
            "stance_weights": (2,), "stance_positions": (2, 3), "stance_rotations": (2, 3, 3),
            "floor_weights": (2, 4), "floor_weight": (), "com_target": (2,),
            "balance_weight": (), "damping": (),
        }
        self.slices: dict[str, tuple[slice, tuple[int, ...]]] = {}
        start = 0
        for name, shape in shapes.items():
            size = int(np.prod(shape, dtype=int))
            self.slices[name] = (slice(start, start + size), shape)
            start += size
        self.size = start
        self.vector = np.zeros(start)
        """(size,) the packed parameters, what the compiled function reads."""
        for name, (where, shape) in self.slices.items():
            # Scalars are 1-element views: assign with view[...] = value or view[0] = value.
            setattr(self, name, self.vector[where].reshape(shape or (1,)))

    def symbolic(self, p):
        """Named nested lists of the entries of a casadi symbol ``p`` (row-major, as the views)."""
        named = {}
        for name, (where, shape) in self.slices.items():
            entries = [p[i] for i in range(where.start, where.stop)]
            if len(shape) == 0:
                named[name] = entries[0]
            elif len(shape) == 1:
                named[name] = entries
            else:
                named[name] = np.array(entries, dtype=object).reshape(shape).tolist()
        return named


class IKStep:
    """The compiled step for one robot model, target layout and set of free joints.

    model: Pinocchio model with a free-flyer root and revolute (RX/RY/RZ) joints.
    target_frames: (K,) frame (link) each target point is fixed to.
    free_joints: the joints the step moves; the others keep their angles.
    urdf_text: the model's URDF (part of the cache key).
    """

    def __init__(self, model, target_frames: Sequence[str], free_joints: Sequence[str],
                 urdf_text: str):
        self.nq = model.nq
        self.target_frames = tuple(target_frames)
        self.free_joints = tuple(free_joints)
        self.parameters = StepParameters(len(self.target_frames), len(self.free_joints),
                                         model.nq)
        self.q = np.zeros(self.nq)
        """(nq,) the configuration the step starts from and ends at (updated in place)."""
        self.status = np.zeros(2)
        """(2,) the last step's largest coordinate (absolute, rad or m), and 1 if a sole corner
        newly went below the floor (its floor weight is then in ``floor_weights``)."""
        self.points = np.zeros((len(self.target_frames), 3))
        """(K, 3) target points at ``q``, m."""
        self.soles = np.zeros((2, 12))
        """(2, 12) left, right sole frame: position (m) and rotation (row-major) at ``q``."""
        self.corners = np.zeros((2, 4))
        """(2, 4) heights of the left and right soles' corners (``SOLE_CORNERS``) at ``q``, m."""
        self.floor_weights = np.zeros((2, 4))
        """(2, 4) the step's floor weights with those of the corners newly below the floor."""
        self._moved = np.zeros(self.nq)  # the output q: the input is not overwritten mid-call
        self._model = model
        key = hashlib.sha256("\n".join([
            Path(__file__).read_text(), urdf_text, repr(self.target_frames),
            repr(self.free_joints), *_code_versions()]).encode()).hexdigest()
        compiled = self._compiled(cache_dir() / f"{key}.so")
        if compiled is None:
            # Python's last-resort handler prints a warning to stderr where nothing else does
            _log.warning("no working C compiler (CC, cc, gcc): the retargeting IK runs in "
                         "casadi's virtual machine, several times slower than compiled")
        self._call, self._measure = compiled or self._virtual_machine()

    def __call__(self) -> None:
        """One step from ``q`` with ``parameters``; ``q``, ``status``, ``points``, ``soles``,
        ``corners`` and ``floor_weights`` are updated in place."""
        self._call()

    def measure(self) -> None:
        """``points``, ``soles`` and ``corners`` at ``q``, which is left as it is."""
        self._measure()

    # -- building -------------------------------------------------------------------------------

    def _functions(self):
        """The step and the measurement (same inputs and outputs; the measurement does not
        move ``q``) as casadi Functions."""
        import casadi as ca

        model = self._model
        n_free = len(self.free_joints)
        nv = 6 + n_free
        q = ca.SX.sym("q", self.nq)
        p = ca.SX.sym("p", self.parameters.size)
        par = self.parameters.symbolic(p)
        free_q = [model.joints[model.getJointId(name)].idx_q for name in self.free_joints]

        def kinematics(config, base_rotation, base_position):
            """World rotation and position of every joint frame (lists by joint id)."""
            rotations, positions = [None, base_rotation], [None, base_position]
            for j in range(2, model.njoints):
                parent = model.parents[j]
                placement = model.jointPlacements[j]
                rotation = rotations[parent] @ ca.DM(placement.rotation)
                position = positions[parent] + rotations[parent] @ ca.DM(placement.translation)
                rotations.append(rotation @ _axis_rotation(
                    _AXES[model.joints[j].shortname()], config[model.joints[j].idx_q]))
                positions.append(position)
            return rotations, positions

        def frame_pose(rotations, positions, name):
            frame = model.frames[model.getFrameId(name)]
            j = frame.parentJoint
            return (rotations[j] @ ca.DM(frame.placement.rotation),
                    positions[j] + rotations[j] @ ca.DM(frame.placement.translation))

        def base_of(config):
            x, y, z, w = (config[i] for i in range(3, 7))
            rotation = ca.vertcat(
                ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
                ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
                ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))
            return rotation, config[0:3]

        base_rotation, base_position = base_of(q)
        rotations, positions = kinematics(q, base_rotation, base_position)
        column = {model.getJointId(name): 6 + i for i, name in enumerate(self.free_joints)}
        axes = {j: rotations[j][:, _AXES[model.joints[j].shortname()]] for j in column}

        def chain(j):
            """The free joints between the root and joint j (ids)."""
            ids = []
            while j > 1:
                if j in column:
                    ids.append(j)
                j = model.parents[j]
            return ids

        def point_jacobian(point, j):
            """(3, nv) d point / d (base twist, free joints) of a point moved by joint j: the
            base's local linear and angular velocity, then each joint's axis × lever."""
            jacobian = ca.SX(3, nv)
            jacobian[:, 0:3] = base_rotation
            jacobian[:, 3:6] = -_skew(point - base_position) @ base_rotation
            for i in chain(j):
                jacobian[:, column[i]] = ca.cross(axes[i], point - positions[i])
            return jacobian

        def angular_jacobian(j):
            """(3, nv) world angular velocity of joint j's frame per (base twist, free joints)."""
            jacobian = ca.SX(3, nv)
            jacobian[:, 3:6] = base_rotation
            for i in chain(j):
                jacobian[:, column[i]] = axes[i]
            return jacobian

        values, jacobians = [], []  # weighted residual rows and their Jacobians

        def add(weight, residual, jacobian):
            values.append(ca.sqrt(weight) * residual)
            jacobians.append(ca.sqrt(weight) * jacobian)

        for k, name in enumerate(self.target_frames):
            rotation, position = frame_pose(rotations, positions, name)
            point = position + rotation @ ca.vertcat(*par["target_offsets"][k])
            add(par["target_weights"][k], point - ca.vertcat(*par["target_positions"][k]),
                point_jacobian(point, model.frames[model.getFrameId(name)].parentJoint))
        # Orientation rows: the error is the rotation from the sole to its target,
        # log3(R_target Rᵀ), and its Jacobian the sole's angular velocity Jacobian, both in the
        # world for the lock, both along one axis of the target frame for the level tasks. An
        # error toward the target is a negative residual (J dv = error).
        for s, side in enumerate(SIDES):
            rotation, position = frame_pose(rotations, positions, SOLE_FRAMES[side])
            joint = model.frames[model.getFrameId(SOLE_FRAMES[side])].parentJoint
            angular = angular_jacobian(joint)
            level, pitch_level = _level_targets(*par["level_forward"][s])
            for weight, target, axis in ((par["level_weight"], level, 0),
                                         (par["pitch_level_weight"], pitch_level, 1)):
                error = target.T @ _log3(target @ rotation.T)
                add(weight, -error[axis], (target.T @ angular)[axis, :])
            locked = par["stance_weights"][s]
            add(locked, position - ca.vertcat(*par["stance_positions"][s]),
                point_jacobian(position, joint))
            add(locked, -_log3(_matrix(par["stance_rotations"][s]) @ rotation.T), angular)
            for c, corner in enumerate(SOLE_CORNERS):
                point = position + rotation @ ca.DM(corner)
                add(par["floor_weights"][s][c], point[2], point_jacobian(point, joint)[2, :])
        # The centre of mass moves with a joint as the mass beyond it does.
        masses = [model.inertias[j].mass for j in range(model.njoints)]
        centres = [None] + [positions[j] + rotations[j] @ ca.DM(model.inertias[j].lever)
                            for j in range(1, model.njoints)]
        total = sum(masses[1:])
        com = sum(masses[j] * centres[j] for j in range(1, model.njoints)) / total
        com_jacobian = ca.SX(3, nv)
        com_jacobian[:, 0:3] = base_rotation
        com_jacobian[:, 3:6] = -_skew(com - base_position) @ base_rotation
        for i in column:
            beyond = [j for j in range(1, model.njoints) if i in chain(j)]
            mass = sum(masses[j] for j in beyond)
            moment = sum(masses[j] * centres[j] for j in beyond)
            com_jacobian[:, column[i]] = ca.cross(axes[i], moment - mass * positions[i]) / total
        add(par["balance_weight"], com[0:2] - ca.vertcat(*par["com_target"]),
            com_jacobian[0:2, :])
        residual, jacobian = ca.vertcat(*values), ca.vertcat(*jacobians)

        free_angles = ca.vertcat(*[q[i] for i in free_q])
        limits = ca.vertcat(*par["limits_lower"]), ca.vertcat(*par["limits_upper"])
        previous = ca.vertcat(*[par["previous"][i] for i in free_q])
        before = ca.vertcat(*[par["before"][i] for i in free_q])
        history = par["history"]
        # After the first frame: the posture target is the previous frames moved on at constant
        # speed, and the bounds are the limits narrowed to one frame's reach from the previous.
        guess = ca.if_else(history > 1.5, 2 * previous - before, previous)
        posture = ca.if_else(history > 0.5, ca.fmin(ca.fmax(guess, limits[0]), limits[1]),
                             ca.vertcat(*par["posture"]))
        reach = ca.vertcat(*par["reach"])
        bounds = (ca.if_else(history > 0.5,
                             ca.fmax(limits[0], ca.fmin(previous, limits[1]) - reach), limits[0]),
                  ca.if_else(history > 0.5,
                             ca.fmin(limits[1], ca.fmax(previous, limits[0]) + reach), limits[1]))
        posture_weight, yaw_weights = par["posture_weight"], ca.vertcat(*par["yaw_weights"])
        diagonal = ca.vertcat(ca.DM.zeros(6), posture_weight + yaw_weights) + par["damping"]
        # JᵀJ's upper triangle only (the lower one is never built), mirrored.
        upper_half = ca.triu(jacobian.T @ jacobian)
        hessian = upper_half + ca.triu(upper_half, False).T + ca.diag(diagonal)
        gradient = jacobian.T @ residual + ca.vertcat(
            ca.DM.zeros(6),
            posture_weight * (free_angles - posture)
            + yaw_weights * (free_angles - ca.vertcat(*par["yaw_home"])))
        lower = ca.vertcat(-ca.inf * ca.DM.ones(6), bounds[0] - free_angles)
        upper = ca.vertcat(ca.inf * ca.DM.ones(6), bounds[1] - free_angles)
        linearise = ca.Function("linearise", [q, p],
                                ca.cse([hessian, gradient, lower, upper]))

        # The step: the base by the exponential of its local twist (as pinocchio.integrate), the
        # free joints by their angles. Series near a zero angle keep it finite and exact.
        step = ca.SX.sym("step", nv)
        omega = step[3:6]
        angle = ca.norm_2(omega)
        squared = angle**2
        small = angle < 1e-4
        safe = ca.if_else(small, 1.0, angle)
        half = ca.if_else(small, 0.5 - squared / 48, ca.sin(safe / 2) / safe)
        linear_turn = ca.if_else(small, 0.5 - squared / 24, (1 - ca.cos(safe)) / safe**2)
        linear_bend = ca.if_else(small, 1 / 6 - squared / 120, (safe - ca.sin(safe)) / safe**3)
        cross = _skew(omega)
        translation = (ca.SX.eye(3) + linear_turn * cross + linear_bend * cross @ cross) @ step[0:3]
        dx, dy, dz, dw = half * omega[0], half * omega[1], half * omega[2], ca.cos(angle / 2)
        x, y, z, w = (q[i] for i in range(3, 7))
        quaternion = ca.vertcat(w * dx + x * dw + y * dz - z * dy,
                                w * dy - x * dz + y * dw + z * dx,
                                w * dz + x * dy - y * dx + z * dw,
                                w * dw - x * dx - y * dy - z * dz)
        stepped = ca.SX(q)
        stepped[0:3] = base_position + base_rotation @ translation
        stepped[3:7] = quaternion / ca.norm_2(quaternion)
        for i, index in enumerate(free_q):
            stepped[index] = q[index] + step[6 + i]
        integrate = ca.Function("integrate", [q, step], [stepped])

        points, soles, corners = [], [], []
        for k, name in enumerate(self.target_frames):
            rotation, position = frame_pose(rotations, positions, name)
            points.append(position + rotation @ ca.vertcat(*par["target_offsets"][k]))
        for side in SIDES:
            rotation, position = frame_pose(rotations, positions, SOLE_FRAMES[side])
            soles.append(ca.vertcat(position, ca.reshape(rotation.T, 9, 1)))
            corners.extend((position + rotation @ ca.DM(corner))[2] for corner in SOLE_CORNERS)
        corners = ca.vertcat(*corners)
        floor = ca.vertcat(*[w for side in par["floor_weights"] for w in side])
        newly = (corners < 0) * (floor == 0) * (par["floor_weight"] > 0)
        measure = ca.Function("measure", [q, p], [
            ca.vertcat(*points), ca.vertcat(*soles), corners,
            ca.mmax(newly), floor + newly * par["floor_weight"]])

        qp = ca.conic("qp", "daqp", {"h": linearise.sparsity_out(0), "a": ca.Sparsity(0, nv)},
                      {"error_on_fail": False, "print_problem": False, "print_time": False})
        state = ca.MX.sym("q", self.nq)
        parameters = ca.MX.sym("p", self.parameters.size)
        h, g, lbx, ubx = linearise(state, parameters)
        # daqp meets the bounds to its tolerance (~1e-6); projecting onto them keeps them hard.
        move = ca.fmin(ca.fmax(qp(h=h, g=g, lbx=lbx, ubx=ubx)["x"], lbx), ubx)
        stepped = integrate(state, move)
        points, soles, corners, pushed, floor = measure(stepped, parameters)
        step = ca.Function(FUNCTION_NAME, [state, parameters],
                           [stepped, ca.vertcat(ca.mmax(ca.fabs(move)), pushed), points, soles,
                            corners, floor])
        points, soles, corners, _, _ = measure(state, parameters)
        measured = ca.Function(f"{FUNCTION_NAME}_measure", [state, parameters],
                               [state, ca.DM.zeros(2), points, soles, corners, ca.DM.zeros(8)])
        return step, measured

    def _compiled(self, library: Path):
        """The step's and the measurement's calls from the compiled library at ``library``,
        compiled first if not there (or not loadable); ``None`` when no C compiler is found or
        compiling fails."""
        for attempt in range(2):
            if (attempt or not library.exists()) and not self._compile(library):
                return None
            try:
                loaded = ctypes.CDLL(str(library))
            except OSError:  # a damaged cache entry: built again
                continue
            with contextlib.suppress(OSError):
                os.utime(library)  # used now: kept by the pruning (_prune_cache)
            return (self._bind(loaded, FUNCTION_NAME),
                    self._bind(loaded, f"{FUNCTION_NAME}_measure"))
        return None

    def _compile(self, library: Path) -> bool:
        """Generate the C source and compile it into ``library`` (written whole or not at all);
        False without a working C compiler."""
        import casadi as ca

        compiler = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
        if compiler is None:
            return False
        _log.warning("compiling the retargeting IK for this marker layout into %s (once per "
                     "layout and version; about 10 s)", library)
        root = _casadi_root()
        with tempfile.TemporaryDirectory() as folder:
            generator = ca.CodeGenerator(f"{FUNCTION_NAME}.c", {"with_header": False})
            for function in self._functions():
                generator.add(function)
            generator.generate(f"{folder}/")
            built = Path(folder) / "step.so"
            command = [compiler, "-O2", "-fPIC", "-shared", f"{folder}/{FUNCTION_NAME}.c",
                       f"-I{root / 'include'}", str(root / "libdaqpstat.a"), "-lm",
                       "-o", str(built)]
            if subprocess.run(command, capture_output=True).returncode != 0:
                return False
            try:
                library.parent.mkdir(parents=True, exist_ok=True)
                partial = library.with_name(f"{library.name}.{os.getpid()}.partial")
                shutil.copyfile(built, partial)
                os.replace(partial, library)
            except OSError:
                return False
        _prune_cache(library.parent)
        return True

    @property
    def _outputs(self) -> tuple[np.ndarray, ...]:
        return (self._moved, self.status, self.points, self.soles, self.corners,
                self.floor_weights)

    def _virtual_machine(self):
        """The two calls in casadi's virtual machine."""
        def bound(function):
            def call():
                for out, value in zip(self._outputs, function(self.q, self.parameters.vector),
                                      strict=True):
                    out[...] = np.asarray(value).reshape(out.shape)
                self.q[:] = self._moved
            return call
        return tuple(bound(function) for function in self._functions())

    def _bind(self, library: ctypes.CDLL, name: str):
        """A call of the compiled function ``name`` on this object's arrays (no copies)."""
        function = getattr(library, name)
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(library, f"{name}_work")(*(ctypes.byref(size) for size in sizes))
        n_arg, n_res, n_iw, n_w = (size.value for size in sizes)
        getattr(library, f"{name}_incref")()
        memory = getattr(library, f"{name}_checkout")()
        pointer = ctypes.POINTER(ctypes.c_double)
        arguments = (pointer * n_arg)(
            *(a.ctypes.data_as(pointer) for a in (self.q, self.parameters.vector)))
        results = (pointer * n_res)(*(a.ctypes.data_as(pointer) for a in self._outputs))
        iw, w = np.zeros(n_iw, dtype=np.int64), np.zeros(n_w)
        function.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                             ctypes.c_void_p, ctypes.c_int]
        function.restype = ctypes.c_int
        # The arrays must outlive the call: the closure keeps them.
        buffers = (arguments, results, iw.ctypes.data, w.ctypes.data, iw, w)

        q, moved = self.q, self._moved

        def call():
            if function(buffers[0], buffers[1], buffers[2], buffers[3], memory):
                raise RuntimeError(f"{name} failed")
            q[:] = moved
        return call


def _axis_rotation(axis: int, angle):
    import casadi as ca

    c, s = ca.cos(angle), ca.sin(angle)
    rotation = ca.SX.eye(3)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    rotation[i, i], rotation[i, j], rotation[j, i], rotation[j, j] = c, -s, s, c
    return rotation


def _matrix(rows):
    """A 3 × 3 SX matrix from nested lists of entries."""
    import casadi as ca

    return ca.vertcat(*[ca.horzcat(*row) for row in rows])


def _level_targets(fx, fy, fz):
    """The level targets of a sole whose forward axis is (fx, fy, fz): its heading and pitch
    with no roll, and its heading alone (3 × 3 rotations). across = z × forward, normalised:
    horizontal; up = forward × across."""
    import casadi as ca

    norm = ca.fmax(ca.sqrt(fx**2 + fy**2), 1e-9)
    ax, ay = -fy / norm, fx / norm
    return (_matrix([[fx, ax, -fz * ay], [fy, ay, fz * ax], [fz, 0, fx * ay - fy * ax]]),
            _matrix([[ay, ax, 0], [-ax, ay, 0], [0, 0, 1]]))


def _vee(m):
    """The vector of the skew-symmetric part of a 3 × 3 matrix (of an angular velocity's)."""
    import casadi as ca

    return ca.vertcat(m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]) / 2


def _log3(rotation):
    """The rotation vector of a rotation matrix (as pinocchio.log3, away from a half turn)."""
    import casadi as ca

    cosine = ca.fmin(1.0, ca.fmax(-1.0, (rotation[0, 0] + rotation[1, 1] + rotation[2, 2] - 1) / 2))
    angle = ca.acos(cosine)
    small = angle < 1e-4
    ratio = ca.if_else(small, 1 + angle**2 / 6, angle / ca.sin(ca.if_else(small, 1.0, angle)))
    return ratio * _vee(rotation)


def _skew(v):
    import casadi as ca

    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]),
                      ca.horzcat(-v[1], v[0], 0))


def _code_versions() -> tuple[str, str]:
    """casadi's and Pinocchio's versions (the code generator, the model's parser), as the
    run's outputs record them."""
    versions = software_versions()
    return versions["casadi"], versions["pin"]


def _prune_cache(folder: Path) -> None:
    """Delete the compiled steps (and partial writes) in ``folder`` unused for
    ``CACHE_MAX_AGE_S``."""
    import time

    oldest = time.time() - CACHE_MAX_AGE_S
    for entry in [*folder.glob("*.so"), *folder.glob("*.partial")]:
        with contextlib.suppress(OSError):
            if entry.stat().st_mtime < oldest:
                entry.unlink()


def cache_dir() -> Path:
    """Where compiled steps are kept (``CACHE_ENV``, else the user's cache directory)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "hoap2-eigenpose" / "retarget-ik"


def _casadi_root() -> Path:
    import importlib.util

    return Path(importlib.util.find_spec("casadi").origin).parent
