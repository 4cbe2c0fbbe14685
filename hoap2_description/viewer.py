"""The toolkit's one meshcat viewer: the robot at a configuration, point clouds, curves, replays.

Every stage's CLI uses it (``--view`` to watch in a browser through a meshcat server, ``--html``
to write a self-contained replay that opens offline). The robot is drawn from the URDF's visual
primitives (boxes, cylinders, spheres; read with yourdfpy), placed link by link with Pinocchio's
forward kinematics, so what you see is exactly the model the solvers use.

Shapes: a configuration is (25,) joint angles in the canonical order (rad) plus a (7,) base pose
(x, y, z m; qx, qy, qz, qw); points are (N, 3) m in the world; animations take (T, ...) arrays
sampled at ``rate`` Hz.
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoap2_description.configuration import to_pinocchio_q
from hoap2_description.fileio import atomic_write_bytes
from hoap2_description.models import URDF_PATH, load_pinocchio_model

ROBOT = "robot"
DEFAULT_ROBOT_COLOUR = (0.7, 0.7, 0.7, 1.0)
# meshcat draws a cylinder along its y axis, URDF along z: turn it a quarter about x.
_CYLINDER_TO_URDF = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0],
                              [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class VisualShape:
    """One visual primitive of a link. geometry: a meshcat geometry; origin: (4, 4) in the link
    frame; rgba: colour, 0-1."""

    link: str
    index: int
    geometry: object
    origin: np.ndarray
    rgba: tuple[float, float, float, float]


def robot_shapes(urdf_path: Path = URDF_PATH) -> list[VisualShape]:
    """The visual primitives of every link of the URDF (meshes are skipped: HOAP-2 has none)."""
    import meshcat.geometry as mg
    import yourdfpy

    urdf = yourdfpy.URDF.load(str(urdf_path), load_meshes=False, build_scene_graph=False)
    named = {m.name: m for m in urdf.robot.materials}
    shapes = []
    for link in urdf.robot.links:
        for index, visual in enumerate(link.visuals):
            geometry = visual.geometry
            origin = np.eye(4) if visual.origin is None else np.asarray(visual.origin, float)
            if geometry.box is not None:
                shape = mg.Box(list(geometry.box.size))
            elif geometry.cylinder is not None:
                shape = mg.Cylinder(geometry.cylinder.length, geometry.cylinder.radius)
                origin = origin @ _CYLINDER_TO_URDF
            elif geometry.sphere is not None:
                shape = mg.Sphere(geometry.sphere.radius)
            else:
                continue
            shapes.append(VisualShape(link.name, index, shape, origin,
                                      _colour(visual.material, named)))
    return shapes


def _colour(material, named: dict) -> tuple[float, float, float, float]:
    for candidate in (material, named.get(getattr(material, "name", None))):
        color = getattr(candidate, "color", None)
        if color is not None and color.rgba is not None:
            return tuple(float(c) for c in color.rgba)
    return DEFAULT_ROBOT_COLOUR


def _hex(rgba) -> int:
    r, g, b = (round(255 * float(c)) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


class Viewer:
    """A meshcat scene holding HOAP-2 and any points and curves.

    ``Viewer()`` starts its own meshcat server (a subprocess, stopped by ``close``); pass
    ``zmq_url`` to use a running one. Use as a context manager to close it reliably.
    """

    def __init__(self, zmq_url: str | None = None, urdf_path: Path = URDF_PATH,
                 draw_robot: bool = True):
        import meshcat

        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL
            self.vis = meshcat.Visualizer(zmq_url=zmq_url)
        self._model = load_pinocchio_model()
        self._data = self._model.createData()
        self._shapes = robot_shapes(urdf_path) if draw_robot else []
        self._frame_ids = {s.link: self._model.getFrameId(s.link) for s in self._shapes}
        for shape in self._shapes:
            import meshcat.geometry as mg

            material = mg.MeshLambertMaterial(color=_hex(shape.rgba), opacity=shape.rgba[3])
            self.vis[self._shape_path(shape)].set_object(shape.geometry, material)

    @property
    def url(self) -> str:
        """The address to open in a browser."""
        return self.vis.url()

    def close(self) -> None:
        """Stop the meshcat server this viewer started (if it started one)."""
        server = getattr(self.vis.window, "server_proc", None)
        if server is not None and server.poll() is None:
            server.kill()
            server.wait()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- drawing --------------------------------------------------------------------------------

    def show_configuration(self, q: np.ndarray, base_pose: np.ndarray | None = None) -> None:
        """Place the robot at joint angles ``q`` (25,) rad and ``base_pose`` (7,)."""
        for path, transform in self._robot_transforms(q, base_pose).items():
            self.vis[path].set_transform(transform)

    def show_points(self, name: str, points: np.ndarray, rgba=(1.0, 0.2, 0.2, 1.0),
                    size: float = 0.008) -> None:
        """Draw (N, 3) points (m) as a point cloud under ``name``; NaN rows are skipped."""
        import meshcat.geometry as mg

        points = np.asarray(points, dtype=float).reshape(-1, 3)
        points = points[np.all(np.isfinite(points), axis=1)]
        colours = np.tile(np.asarray(rgba[:3], dtype=np.float32), (len(points), 1))
        self.vis[name].set_object(mg.PointCloud(points.T.astype(np.float32), colours.T,
                                                size=size))

    def show_curve(self, name: str, points: np.ndarray, rgba=(0.1, 0.6, 0.1, 1.0)) -> None:
        """Draw a polyline through (N, 3) points (m) under ``name``."""
        import meshcat.geometry as mg

        points = np.asarray(points, dtype=float).reshape(-1, 3)
        points = points[np.all(np.isfinite(points), axis=1)]
        self.vis[name].set_object(mg.Line(mg.PointsGeometry(points.T.astype(np.float32)),
                                          mg.LineBasicMaterial(color=_hex(rgba))))

    def animate(self, rate: float, q: np.ndarray | None = None,
                base_pose: np.ndarray | None = None,
                points: Mapping[str, tuple[np.ndarray, tuple]] | None = None,
                max_rate: float = 30.0, marker_size: float = 0.01) -> None:
        """Play a motion: the robot at (T, 25) ``q`` and (T, 7) ``base_pose``, and moving point
        sets ``points`` {name: ((T, N, 3) m, rgba)}, NaN for a point not seen in a frame.

        Frames are thinned to at most ``max_rate`` per second (a browser shows no more, and the
        replay stays small). Each moving point is a small sphere whose transform is animated.
        """
        import meshcat.animation as ma
        import meshcat.geometry as mg

        lengths = [len(q)] if q is not None else []
        lengths += [len(p) for p, _ in (points or {}).values()]
        if not lengths:
            return
        step = max(1, int(np.ceil(rate / max_rate)))
        frames = range(0, min(lengths), step)
        for name, (positions, rgba) in (points or {}).items():
            material = mg.MeshLambertMaterial(color=_hex(rgba))
            for k in range(positions.shape[1]):
                self.vis[f"{name}/{k}"].set_object(mg.Sphere(marker_size / 2), material)
        animation = ma.Animation(default_framerate=rate / step)
        for index, t in enumerate(frames):
            with animation.at_frame(self.vis, index) as frame:
                if q is not None:
                    pose = None if base_pose is None else base_pose[t]
                    for path, transform in self._robot_transforms(q[t], pose).items():
                        frame[path].set_transform(transform)
                for name, (positions, _) in (points or {}).items():
                    for k, point in enumerate(positions[t]):
                        frame[f"{name}/{k}"].set_transform(_placement(point))
        self.vis.set_animation(animation, play=True, repetitions=0)

    def look_at(self, target: np.ndarray, offset=(0.8, -0.9, 0.45)) -> None:
        """Point the camera at ``target`` (3,) m from ``offset`` (3,) m away (world x, y, z)."""
        import meshcat.transformations as tf

        self.vis["/Cameras/default"].set_transform(tf.translation_matrix(np.asarray(target)))
        # The camera object lives in meshcat's y-up frame under the z-up world.
        x, y, z = offset
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])

    def static_html(self) -> str:
        """The scene (with its animation) as one self-contained HTML page."""
        return self.vis.static_html()

    def save_html(self, path: str | os.PathLike) -> Path:
        """Write ``static_html`` to ``path`` atomically."""
        return atomic_write_bytes(path, self.static_html().encode("utf-8"))

    # -- internals ------------------------------------------------------------------------------

    @staticmethod
    def _shape_path(shape: VisualShape) -> str:
        return f"{ROBOT}/{shape.link}/{shape.index}"

    def _robot_transforms(self, q: np.ndarray, base_pose: np.ndarray | None) -> dict:
        import pinocchio

        pinocchio.framesForwardKinematics(self._model, self._data,
                                          to_pinocchio_q(self._model, q, base_pose))
        return {self._shape_path(shape):
                self._data.oMf[self._frame_ids[shape.link]].homogeneous @ shape.origin
                for shape in self._shapes}


def _placement(point: np.ndarray) -> np.ndarray:
    """A transform putting an object at ``point``; a missing point (NaN) is hidden far below."""
    transform = np.eye(4)
    transform[:3, 3] = point if np.all(np.isfinite(point)) else (0.0, 0.0, -100.0)
    return transform
