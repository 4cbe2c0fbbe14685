"""Learning sweeps: a TOML spec of cells (motions × seeds × settings × robots), each cell one
``hoap2-learn`` job in its own directory, run on the batch engine, and their aggregate table.

A spec (the schema in full: README.md, "Sweeps"; an example: examples/sweeps/)::

    [sweep]                      # optional: name (default the file's stem), plots, replay
    [settings]                   # LearningConfig settings of every cell
    [motions.NAME]               # source ("reference-gait", a mocap file, a .npz), dims,
                                 # embedding, retarget (options), settings
    [variants.NAME]              # named LearningConfig settings ("default": none)
    [grid]                       # the product of motions × variants × robots × seeds
    [[cells]]                    # and/or single cells: motion, variant, robot, seed, settings

A cell's settings are, later ones winning: ``LearningConfig``'s defaults, ``MOCAP_LEARNING``
for a mocap file (as ``hoap2-learn``), ``[settings]``, the motion's ``settings``, the variant's,
the cell's own; then its seed and robot. A robot may name the cell's seed as ``{seed}``
(``"sim-gap:{seed}"``: seed s learns on robot ``sim-gap:s``, as the learning bench does).

Each cell learns in ``OUT/cells/<id>`` (``planner.pipeline.learn``), so that it resumes from
its own checkpoint; the driver writes ``cell.json`` there when the cell ends, and a rerun skips
the cells whose ``cell.json`` holds the same job, finished. The aggregate is ``sweep.csv``,
``sweep.json`` and ``sweep.html`` in OUT, rewritten after every cell. The reference gait is
generated once, into ``OUT/reference-gait.npz`` (``reference_gait``).
"""

from __future__ import annotations

import csv
import dataclasses
import html
import importlib
import io
import itertools
import json
import math
import os
import re
import tomllib
import types
import typing
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from hoap2_description.engine import EngineName, TaskResult, make_engine
from hoap2_description.exitcodes import ExitCode
from hoap2_description.fileio import atomic_write_bytes, software_versions
from hoap2_description.trajectory import JointTrajectory
from planner.checkpoint import check_output_directory, digest
from planner.config import LearningConfig
from planner.exceptions import LearningError, SweepSpecError
from planner.pipeline import (
    MOCAP_LEARNING,
    REFERENCE_GAIT,
    is_mocap,
    load_motion,
    trajectory_digest,
)
from planner.report import BASELINES, baseline_verdicts, format_table, gamma, learned

DEFAULT_VARIANT = "default"
"""The variant with no settings of its own, there unless a spec defines one by that name."""
AXES = ("motions", "variants", "robots", "seeds")
"""The axes of ``[grid]``, in the order of a cell's id."""
SEED_PLACEHOLDER = "{seed}"
"""In a robot name: the cell's learning seed."""
AXIS_SETTINGS = {"seed": "seeds", "robot": "robots"}
"""``LearningConfig`` fields a cell's axes set, never its settings."""
RETARGET_ARGUMENTS = ("markerset", "units", "up", "start", "end", "rate", "calibrate_feet",
                      "accept_implausible")
"""``retarget.retarget_file``'s arguments beside the ``IKOptions`` fields."""
CELL_FILE = "cell.json"
"""What the driver writes into a cell's directory when the cell ends."""
REFERENCE_GAIT_FILE = "reference-gait.npz"
"""In OUT: the reference gait every reference cell of the sweep learns (``reference_gait``)."""
COLUMNS = ("cell", "motion", "variant", "robot", "seed", "status", "exit_status", "success",
           "scale", "gyro_x", "gyro_y", "gyro_z", "gamma",
           *(f"gamma_ratio_{b}" for b in BASELINES), "baselines_beaten", "distance_m", "steps",
           "episodes", "wall_s", "dir", "report", "message")
"""The aggregate's columns: see ``cell_row``."""


@dataclass(frozen=True)
class Motion:
    """A motion of a spec: ``source``, ``REFERENCE_GAIT`` or a file's absolute path (a mocap
    file or a ``JointTrajectory`` .npz); ``dims``, ``embedding``: ``hoap2-learn``'s
    ``--dims`` and ``--embedding`` (None: the default for ``dims``); ``retarget``: options of
    ``retarget.retarget_file`` for a mocap file; ``settings``: ``LearningConfig`` settings of
    its cells; ``sha256``: the file's content hash (None for the reference gait)."""

    name: str
    source: str
    dims: int = 3
    embedding: str | None = None
    retarget: dict[str, Any] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    sha256: str | None = None


@dataclass(frozen=True)
class Cell:
    """One learning job of a sweep: ``motion`` learned with ``config`` (its seed and robot
    included) in ``OUT/cells/<id>``."""

    id: str
    motion: Motion
    variant: str
    robot: str
    seed: int
    config: LearningConfig

    def job(self) -> dict[str, Any]:
        """What the cell learns, as JSON: a finished cell with the same job is not rerun."""
        return {"source": self.motion.source, "sha256": self.motion.sha256,
                "dims": self.motion.dims,
                "embedding": self.motion.embedding, "retarget": self.motion.retarget,
                "config": self.config.to_dict()}


@dataclass(frozen=True)
class SweepSpec:
    """A parsed spec: its file, name, TOML text, cells (in the spec's order) and output options
    (``plots``: each cell's gyro.png and eigenposes.png; ``replay``: its replay.html)."""

    path: Path
    name: str
    text: str
    cells: tuple[Cell, ...]
    plots: bool = True
    replay: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {"path": str(self.path), "name": self.name, "plots": self.plots,
                "replay": self.replay, "text": self.text}


@dataclass(frozen=True)
class CellTask:
    """What a worker needs to run a cell (``run_cell``): the cell and its directory; for the
    reference gait, the motion itself (``reference_gait``), as ``load_motion`` returns it."""

    cell: Cell
    out_dir: str
    plots: bool
    replay: bool
    restart: bool = False
    motion: tuple[JointTrajectory, dict] | None = None


def reference_gait(out_dir: Path) -> tuple[JointTrajectory, dict]:
    """The reference gait of a sweep's cells, as ``load_motion(REFERENCE_GAIT)`` returns it:
    generated once into ``out_dir/REFERENCE_GAIT_FILE`` and read from there by every run of
    the sweep. placo's walk generator differs in the 13th digit from one call to the next,
    and the checkpoint's motion hash is exact: a cell that generated its own gait could not
    resume in another process, and its figures would hang on which worker ran it
    (docs/experiments/2026-12-17-sweeps.md)."""
    path = out_dir / REFERENCE_GAIT_FILE
    if not path.exists():
        load_motion(None)[0].save(path)
    trajectory = JointTrajectory.load(path)
    return trajectory, {"kind": REFERENCE_GAIT,
                        "parameters": trajectory.metadata.get("parameters"),
                        "sha256": trajectory_digest(trajectory)}


class _Reader:
    """Type checks of a spec's values, each error naming the spec file and the key."""

    def __init__(self, path: Path):
        self.path = path

    def error(self, key: str, problem: str) -> SweepSpecError:
        return SweepSpecError(f"{self.path}: {key}: {problem}")

    def table(self, value: Any, key: str, allowed: tuple[str, ...] | None = None) -> dict:
        if not isinstance(value, dict):
            raise self.error(key, f"is {_shown(value)}, expected a table")
        if allowed is not None:
            unknown = sorted(set(value) - set(allowed))
            if unknown:
                raise self.error(key, f"unknown key(s) {', '.join(unknown)}; expected some of "
                                 f"{', '.join(allowed)}")
        return value

    def typed(self, value: Any, key: str, kind: type) -> Any:
        ok = (isinstance(value, (int, float)) and not isinstance(value, bool) if kind is float
              else isinstance(value, int) and not isinstance(value, bool) if kind is int
              else isinstance(value, kind))
        if not ok:
            raise self.error(key, f"is {_shown(value)}, expected {_KIND_NAMES[kind]}")
        return float(value) if kind is float else value

    def items(self, value: Any, key: str, kind: type) -> list:
        if not isinstance(value, list) or not value:
            raise self.error(key, f"is {_shown(value)}, expected a non-empty list of "
                             f"{_KIND_NAMES[kind]}s")
        return [self.typed(v, f"{key}[{i}]", kind) for i, v in enumerate(value)]

    def name(self, value: Any, key: str) -> str:
        self.typed(value, key, str)
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9.+-]*", value):
            raise self.error(key, f"is {value!r}, expected a name of letters, digits, '.', "
                             "'+' and '-' (it names the cell's directory)")
        return value

    def settings(self, value: Any, key: str) -> dict[str, Any]:
        """``LearningConfig`` settings, each checked against its field's type."""
        known = LearningConfig.types()
        for name, setting in self.table(value, key).items():
            where = f"{key}.{name}"
            if name in AXIS_SETTINGS:
                raise self.error(where, f"is set by the cell's {name} (the grid's "
                                 f"{AXIS_SETTINGS[name]}, or a [[cells]] entry's {name}), "
                                 "not by settings")
            if name not in known:
                raise self.error(where, "unknown setting; expected one of LearningConfig's "
                                 f"fields: {', '.join(sorted(known))}")
            self.setting(setting, where, known[name], LearningConfig.choices().get(name))
        return dict(value)

    def setting(self, value: Any, key: str, hint: Any, choices: tuple | None) -> None:
        if isinstance(hint, types.UnionType):  # X | None: TOML has no null, so X
            hint = next(a for a in typing.get_args(hint) if a is not type(None))
        origin = typing.get_origin(hint)
        if choices is not None:
            if value not in choices:
                raise self.error(key, f"is {_shown(value)}, expected one of "
                                 f"{', '.join(map(repr, choices))}")
        elif origin is tuple:
            arguments = typing.get_args(hint)
            if not isinstance(value, list):
                raise self.error(key, f"is {_shown(value)}, expected a list of numbers")
            if Ellipsis not in arguments and len(value) != len(arguments):
                raise self.error(key, f"has {len(value)} values, expected {len(arguments)} "
                                 "numbers")
            for i, v in enumerate(value):
                self.typed(v, f"{key}[{i}]", float)
        elif origin is dict or hint is dict:
            self.table(value, key)
        else:
            self.typed(value, key, hint)


_KIND_NAMES = {str: "a string", int: "an integer", float: "a number", bool: "true or false",
               dict: "a table", list: "a list"}


def _shown(value: Any) -> str:
    kind = {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a table"}.get(type(value), type(value).__name__)
    return f"{value!r} ({kind})" if not isinstance(value, (list, dict)) else kind


def load_spec(path: str | os.PathLike) -> SweepSpec:
    """The spec in TOML file ``path``, every cell's settings checked and its
    ``LearningConfig`` built; ``SweepSpecError`` naming the file, the key and what was
    expected otherwise. Motion files are relative to the spec's directory."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SweepSpecError(f"{path}: cannot read the sweep spec ({exc.strerror or exc})"
                             ) from None
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepSpecError(f"{path}: not valid TOML ({exc})") from None
    read = _Reader(path)
    read.table(document, "the spec", ("sweep", "settings", "motions", "variants", "grid",
                                      "cells"))
    head = read.table(document.get("sweep", {}), "sweep", ("name", "plots", "replay"))
    title = read.name(head.get("name", re.sub(r"[^A-Za-z0-9.+-]", "-", path.stem)),
                      "sweep.name")
    common = read.settings(document.get("settings", {}), "settings")
    motions = {key: _motion(read, key, value, path.parent) for key, value in
               read.table(document.get("motions", {}), "motions").items()}
    if not motions:
        raise read.error("motions", "no motion: expected at least one [motions.NAME] table")
    variants = {DEFAULT_VARIANT: {}}
    for key, value in read.table(document.get("variants", {}), "variants").items():
        read.name(key, f"variants.{key}")
        variants[key] = read.settings(value, f"variants.{key}")
    chosen = [*_grid(read, document, motions, variants),
              *_listed(read, document, motions, variants)]
    if not chosen:
        raise read.error("grid", "no cell: expected a [grid] table or [[cells]] entries")
    cells, seen = [], {}
    for key, name, motion, variant, robot, seed, own in chosen:
        robot_name = robot.replace(SEED_PLACEHOLDER, str(seed))
        cell_id = name or "_".join(
            (motion.name, variant, robot_name.replace(":", "-"), f"seed{seed}"))
        if cell_id in seen:
            raise read.error(key, f"cell {cell_id!r} is also {seen[cell_id]}: expected each "
                             "cell once")
        seen[cell_id] = key
        settings = {**(MOCAP_LEARNING if is_mocap(motion.source) else {}), **common,
                    **motion.settings, **variants[variant], **own}
        try:
            config = LearningConfig.from_dict({**settings, "seed": seed, "robot": robot_name})
        except LearningError as exc:
            raise read.error(key, f"cell {cell_id}: {exc}") from None
        cells.append(Cell(cell_id, motion, variant, robot_name, seed, config))
    return SweepSpec(path, title, text, tuple(cells),
                     read.typed(head.get("plots", True), "sweep.plots", bool),
                     read.typed(head.get("replay", False), "sweep.replay", bool))


def write_grid_spec(path: str | os.PathLike, name: str, motion: Motion,
                    config: LearningConfig, seeds: list[int], robots: list[str], *,
                    plots: bool = True, replay: bool = False) -> SweepSpec:
    """Write a spec to ``path`` whose grid learns ``motion`` with ``config`` (its seed and
    robot aside) on every robot × seed (a robot may hold ``{seed}``), and load it back: each
    cell's config is ``config`` with the cell's seed and robot (``SweepSpecError`` if the spec
    cannot say so: a None setting where the motion's defaults have a value)."""
    settings = {k: v for k, v in config.to_dict().items() if k not in AXIS_SETTINGS
                and v is not None}
    table = {"source": motion.source, "dims": motion.dims,
             **({} if motion.embedding is None else {"embedding": motion.embedding}),
             **({"retarget": motion.retarget} if motion.retarget else {})}
    lines = ["[sweep]", f"name = {_toml(name)}", f"plots = {_toml(plots)}",
             f"replay = {_toml(replay)}", "", f"[motions.{motion.name}]",
             *(f"{key} = {_toml(value)}" for key, value in table.items()), "",
             f"[motions.{motion.name}.settings]",
             *(f"{key} = {_toml(value)}" for key, value in {**motion.settings,
                                                            **settings}.items()), "",
             "[grid]", f"seeds = {_toml(list(seeds))}", f"robots = {_toml(list(robots))}", ""]
    atomic_write_bytes(path, "\n".join(lines).encode())
    spec = load_spec(path)
    for cell in spec.cells:
        expected = dataclasses.replace(config, seed=cell.seed, robot=cell.robot)
        if cell.config != expected:
            raise SweepSpecError(f"{path}: cell {cell.id}: its settings cannot be written as "
                                 f"a spec (a None setting the motion's defaults set?)")
    return spec


def _toml(value: Any) -> str:
    """``value`` (a bool, number, string, list or table of them) as a TOML value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value) if math.isfinite(value) else ("nan" if value != value else
                                                          "inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(map(_toml, value)) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) + "}"
    raise SweepSpecError(f"{value!r}: cannot be written as a TOML value")


def _motion(read: _Reader, key: str, value: Any, base: Path) -> Motion:
    where = f"motions.{key}"
    read.name(key, where)
    value = read.table(value, where, ("source", "dims", "embedding", "retarget", "settings"))
    if "source" not in value:
        raise read.error(f"{where}.source", f"missing: expected {REFERENCE_GAIT!r}, a mocap "
                         "file (C3D/TRC/BVH) or a JointTrajectory .npz")
    source = read.typed(value["source"], f"{where}.source", str)
    sha256 = None
    if source != REFERENCE_GAIT:
        file = Path(os.path.abspath(base / source))
        if not file.is_file():
            raise read.error(f"{where}.source", f"{file}: no such file; expected "
                             f"{REFERENCE_GAIT!r}, a mocap file or a JointTrajectory .npz")
        source, sha256 = str(file), digest(file.read_bytes())
    dims = read.typed(value.get("dims", 3), f"{where}.dims", int)
    if not 1 <= dims <= 25:
        raise read.error(f"{where}.dims", f"is {dims}, expected 1 … 25 eigenpose components")
    embedding = value.get("embedding")
    if embedding is not None and embedding not in ("rbf", "spline"):
        raise read.error(f"{where}.embedding", f"is {_shown(embedding)}, expected 'rbf' or "
                         "'spline'")
    retarget = read.table(value.get("retarget", {}), f"{where}.retarget", _retarget_options())
    if retarget and not is_mocap(source):
        raise read.error(f"{where}.retarget", "given for a motion that is not a mocap file")
    return Motion(key, source, dims, embedding, dict(retarget),
                  read.settings(value.get("settings", {}), f"{where}.settings"), sha256)


def _retarget_options() -> tuple[str, ...]:
    from retarget.ik import IKOptions

    return (*RETARGET_ARGUMENTS, *(f.name for f in fields(IKOptions)))


def _grid(read: _Reader, document: dict, motions: dict[str, Motion],
          variants: dict[str, dict]) -> Iterator[tuple]:
    """The grid's cells: (key, name, motion, variant, robot, seed, settings); its variants are
    by default the spec's ``[variants]``, or "default" if it has none."""
    if "grid" not in document:
        return
    defined = list(document.get("variants", {}))
    grid = read.table(document["grid"], "grid", AXES)
    names = {"motions": read.items(grid.get("motions", list(motions)), "grid.motions", str),
             "variants": read.items(grid.get("variants", defined or [DEFAULT_VARIANT]),
                                    "grid.variants", str),
             "robots": read.items(grid.get("robots", ["sim"]), "grid.robots", str),
             "seeds": read.items(grid.get("seeds", [0]), "grid.seeds", int)}
    _known(read, "grid.motions", names["motions"], motions)
    _known(read, "grid.variants", names["variants"], variants)
    for motion, variant, robot, seed in itertools.product(*(names[a] for a in AXES)):
        yield "grid", None, motions[motion], variant, robot, seed, {}


def _listed(read: _Reader, document: dict, motions: dict[str, Motion],
            variants: dict[str, dict]) -> Iterator[tuple]:
    entries = document.get("cells", [])
    if not isinstance(entries, list):
        raise read.error("cells", f"is {_shown(entries)}, expected [[cells]] entries")
    for i, entry in enumerate(entries):
        key = f"cells[{i}]"
        entry = read.table(entry, key, ("name", "motion", "variant", "robot", "seed",
                                        "settings"))
        if "motion" not in entry:
            raise read.error(f"{key}.motion", f"missing: expected one of {', '.join(motions)}")
        motion = read.typed(entry["motion"], f"{key}.motion", str)
        variant = read.typed(entry.get("variant", DEFAULT_VARIANT), f"{key}.variant", str)
        _known(read, f"{key}.motion", [motion], motions)
        _known(read, f"{key}.variant", [variant], variants)
        own = read.settings(entry.get("settings", {}), f"{key}.settings")
        name = read.name(entry["name"], f"{key}.name") if "name" in entry else None
        yield (key, name, motions[motion], variant,
               read.typed(entry.get("robot", "sim"), f"{key}.robot", str),
               read.typed(entry.get("seed", 0), f"{key}.seed", int), own)


def _known(read: _Reader, key: str, names: list[str], defined: Mapping[str, Any]) -> None:
    for name in names:
        if name not in defined:
            raise read.error(key, f"{name!r} is not defined; expected one of "
                             f"{', '.join(defined)}")


LEARNING_MODULES = ("retarget.pipeline", "planner.plots", "planner.html_report",
                    "hoap2_description.viewer")
"""What ``learn`` imports on first use, beside what this module imports."""


def import_learning() -> None:
    """A sweep worker's warm-up: import what a cell's ``learn`` runs on beside the planner
    (the retargeting, the plots, the report page, the replay's viewer), once per worker when
    the engine starts, so that the first cell on each worker does not pay for it."""
    for module in LEARNING_MODULES:
        importlib.import_module(module)


def expected_cost(cell: Cell) -> float:
    """How long ``cell`` is expected to take, in arbitrary units, for ordering only: a cell
    learning a recorded motion (retargeted, learned from a lower scale, often with blend
    repeats) takes about twice as long as a reference-gait cell, and a longer recording
    longer."""
    if cell.motion.source == REFERENCE_GAIT:
        return 0.0
    return float(Path(cell.motion.source).stat().st_size)


def run_cell(task: CellTask) -> dict[str, Any]:
    """A cell's learning job (a worker's task): ``planner.pipeline.learn`` into its directory,
    resuming its checkpoint. Returns the report and ``hoap2-learn``'s exit status; raises what
    ``learn`` raises (the engine makes it the cell's failure)."""
    from planner.pipeline import learn
    from planner.report import exit_status

    cell = task.cell
    result = learn(None if cell.motion.source == REFERENCE_GAIT else cell.motion.source,
                   task.out_dir, cell.config, dim=cell.motion.dims, method=cell.motion.embedding,
                   plots=task.plots, replay=task.replay, progress=False, restart=task.restart,
                   retarget_options=cell.motion.retarget or None, motion=task.motion)
    return {"report": result.report, "exit_status": int(exit_status(result.report))}


def cell_row(cell: Cell, status: str, report: dict[str, Any] | None = None,
             exit_status: int | None = None, message: str = "") -> dict[str, Any]:
    """The aggregate's row of ``cell`` (``COLUMNS``): status "ok" (it ran: ``exit_status`` is
    ``hoap2-learn``'s), "failed", "timeout" or "pending"; success: it ran and the learned run
    stepped without falling; the learned run's scale, gyro RMS x/y/z (rad/s) and measured Γ;
    Γ / each baseline's Γ (None when either fell) and how many baselines it beats; distance
    (m) and steps; episodes: the runs on the robot but the baselines (probes, learning
    episodes, blend repeats, the final run); wall_s: the job's wall time over every
    invocation; dir and report: paths relative to OUT."""
    directory = f"cells/{cell.id}"
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(cell=cell.id, motion=cell.motion.name, variant=cell.variant, robot=cell.robot,
               seed=cell.seed, status=status, exit_status=exit_status,
               success=exit_status == ExitCode.SUCCESS, dir=directory, message=message)
    final = None if report is None else learned(report)
    if final is None:
        return row
    verdicts = {v["baseline"]: v for v in baseline_verdicts(report)}
    cost = gamma(final)
    row.update(scale=final["scale"], gyro_x=final["gyro_rms"][0], gyro_y=final["gyro_rms"][1],
               gyro_z=final["gyro_rms"][2], gamma=cost if math.isfinite(cost) else None,
               baselines_beaten=f"{sum(v['beaten'] for v in verdicts.values())} of "
                                f"{len(verdicts)}",
               distance_m=final["distance"], steps=final["steps"],
               episodes=sum(r["kind"] != "baseline" for r in report["runs"]),
               wall_s=report.get("wall_time_s"), report=f"{directory}/report.json")
    for name, verdict in verdicts.items():
        row[f"gamma_ratio_{name}"] = verdict["gamma_ratio"]
    return row


@dataclass
class SweepOutcome:
    """What ``run_sweep`` did: one row per cell (``cell_row``, the spec's order), the cells it
    skipped as finished, the aggregate's files and the engine's start-up time (the workers'
    warm-up included)."""

    rows: list[dict[str, Any]]
    skipped: list[str]
    files: dict[str, Path]
    startup_s: float = 0.0
    """s the engine took to start its workers (Ray: ``ray.init``) and warm them up
    (``import_learning``); 0 when nothing ran."""
    warm_up_s: float = 0.0
    """Of ``startup_s``, the warm-up, s."""

    @property
    def errored(self) -> list[str]:
        """The cells that did not run to their end: failed or timed out."""
        return [r["cell"] for r in self.rows if r["status"] in ("failed", "timeout")]


def run_sweep(spec: SweepSpec, out_dir: str | os.PathLike, *, engine: EngineName = "serial",
              workers: int = 2, address: str | None = None, timeout_s: float | None = None,
              restart: bool = False,
              on_result: Callable[[dict[str, Any]], object] | None = None) -> SweepOutcome:
    """Run ``spec``'s cells into ``out_dir`` on the engine (``make_engine``, one thread per
    cell, warmed up by ``import_learning``), the longest expected first (``expected_cost``),
    skipping the finished ones (unless ``restart``: every cell starts over); the
    aggregate is rewritten after every cell, and ``on_result(row)`` is called with each new
    row. A failing cell is a row, never an exception; Ctrl-C stops (KeyboardInterrupt) with
    the cells done written, to resume."""
    # Absolute: a cluster's workers write the cells, and not from the driver's directory.
    out = check_output_directory(out_dir).absolute()
    (out / "cells").mkdir(parents=True, exist_ok=True)
    cells = {cell.id: cell for cell in spec.cells}
    rows = {cell.id: cell_row(cell, "pending") for cell in spec.cells}
    skipped = []
    for cell in spec.cells:
        done = None if restart else _finished(out / "cells" / cell.id, cell)
        if done is not None:
            rows[cell.id] = done
            skipped.append(cell.id)
    meta = {"engine": engine, "workers": workers, "address": address, "timeout_s": timeout_s}
    files = write_aggregate(out, spec, list(rows.values()), meta)
    # The longest cells first, so that the sweep does not end with one worker on a long cell
    # and the others idle (sorted() is stable: the spec's order among equals).
    todo = sorted((cell for cell in spec.cells if cell.id not in skipped),
                  key=expected_cost, reverse=True)
    gait = (reference_gait(out) if any(c.motion.source == REFERENCE_GAIT for c in todo)
            else None)
    tasks = [(cell.id, CellTask(cell, str(out / "cells" / cell.id), spec.plots, spec.replay,
                                restart, gait if cell.motion.source == REFERENCE_GAIT else None))
             for cell in todo]
    startup_s = warm_up_s = 0.0
    if tasks:
        with make_engine(engine, workers=workers, address=address, threads_per_task=1,
                         warm_up=import_learning) as runner:
            startup_s, warm_up_s = runner.startup_s, runner.warm_up_s
            for result in runner.run(run_cell, tasks, timeout_s=timeout_s):
                cell = cells[result.key]
                rows[cell.id] = _record(out / "cells" / cell.id, cell, result)
                files = write_aggregate(out, spec, list(rows.values()), meta)
                if on_result is not None:
                    on_result(rows[cell.id])
    return SweepOutcome(list(rows.values()), skipped, files, startup_s, warm_up_s)


def _finished(directory: Path, cell: Cell) -> dict[str, Any] | None:
    """The row in ``directory``'s ``cell.json`` if it records this cell's job, run to its end;
    None otherwise (no file, another job, a failed or unreadable one: the cell runs)."""
    try:
        record = json.loads((directory / CELL_FILE).read_text())
    except (OSError, ValueError):
        return None
    if record.get("status") != "ok" or record.get("job") != _json(cell.job()):
        return None
    return record["row"]


def _record(directory: Path, cell: Cell, result: TaskResult) -> dict[str, Any]:
    """The row of an ended cell, written with its job into ``directory``'s ``cell.json``."""
    value = result.value if result.status == "ok" else {}
    row = cell_row(cell, result.status, value.get("report"), value.get("exit_status"),
                   result.message)
    record = {"cell": cell.id, "job": cell.job(), "status": result.status,
              "message": result.message, "seconds": result.seconds, "row": row}
    atomic_write_bytes(directory / CELL_FILE, json.dumps(record, indent=1).encode())
    return row


def _json(value: Any) -> Any:
    return json.loads(json.dumps(value))


def write_aggregate(out: Path, spec: SweepSpec, rows: list[dict[str, Any]],
                    meta: dict[str, Any]) -> dict[str, Path]:
    """``sweep.csv``, ``sweep.json`` (the rows, the spec, how it ran, the software versions)
    and ``sweep.html`` (the table, each row linking to its cell's directory and files) in
    ``out``, each written atomically."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    document = {"spec": spec.to_dict(), "run": meta, "software_versions": software_versions(),
                "columns": list(COLUMNS), "cells": rows}
    return {"csv": atomic_write_bytes(out / "sweep.csv", buffer.getvalue().encode()),
            "json": atomic_write_bytes(out / "sweep.json",
                                       json.dumps(document, indent=1).encode()),
            "html": atomic_write_bytes(out / "sweep.html", _html(out, spec, rows).encode())}


TABLE_COLUMNS = (("cell", "cell"), ("status", "status"), ("success", "success"),
                 ("scale", "scale"), ("gyro_x", "gyro x"), ("gyro_y", "gyro y"),
                 ("gyro_z", "gyro z"), ("gamma", "Γ"),
                 ("gamma_ratio_unoptimised", "Γ/unopt"),
                 ("gamma_ratio_learned_duration", "Γ/retimed"),
                 ("gamma_ratio_best_even", "Γ/best even"), ("baselines_beaten", "beats"),
                 ("distance_m", "dist m"), ("steps", "steps"), ("episodes", "episodes"),
                 ("wall_s", "wall s"))
"""The printed and HTML table's columns: (row key, heading)."""


def _cell_text(key: str, value: Any) -> str:
    if value is None:
        return "-"
    if key == "success":
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.0f}" if key == "wall_s" else f"{value:.3f}"
    return str(value)


def _status(row: dict[str, Any]) -> str:
    """"ok" with ``hoap2-learn``'s exit status (0 stepped, 4 fell, 5 did not step), or the
    failure."""
    return f"ok ({row['exit_status']})" if row["status"] == "ok" else row["status"]


def format_sweep(rows: list[dict[str, Any]]) -> str:
    """The aggregate as a plain-text table, with the failures' messages below it."""
    table = format_table([[_status(r) if k == "status" else _cell_text(k, r[k])
                           for k, _ in TABLE_COLUMNS] for r in rows],
                         [h for _, h in TABLE_COLUMNS])
    failures = [f"{r['cell']}: {r['status']}: {r['message']}" for r in rows
                if r["status"] in ("failed", "timeout")]
    return "\n".join([table, *failures])


def _html(out: Path, spec: SweepSpec, rows: list[dict[str, Any]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for _, h in TABLE_COLUMNS) + "<th>files</th>"
    body = []
    for row in rows:
        cells = []
        for key, _ in TABLE_COLUMNS:
            text = html.escape(_status(row) if key == "status" else _cell_text(key, row[key]))
            if key == "cell":
                text = f'<a href="{html.escape(row["dir"])}/">{text}</a>'
            cells.append(f"<td>{text}</td>")
        links = [f'<a href="{html.escape(row["dir"])}/{name}">{name}</a>'
                 for name in ("report.json", "report.html", "gyro.png", "replay.html")
                 if (out / row["dir"] / name).exists()]
        cells.append(f"<td>{' '.join(links)}</td>")
        kind = "ok" if row["success"] else "failed" if row["status"] != "ok" else "no"
        title = html.escape(row["message"] or "", quote=True)
        body.append(f'<tr class="{kind}" title="{title}">{"".join(cells)}</tr>')
    return ("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\">"
            f"<title>sweep {html.escape(spec.name)}</title><style>"
            "body{font-family:sans-serif}table{border-collapse:collapse}"
            "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}"
            "tr.ok{background:#e8f6e8}tr.no{background:#fdf3d8}tr.failed{background:#f8e0e0}"
            "</style></head><body>"
            f"<h1>sweep {html.escape(spec.name)}</h1><p>spec {html.escape(str(spec.path))}, "
            f"{len(rows)} cells; status ok (exit status of hoap2-learn: 0 stepped, 4 fell, "
            "5 did not step), failed, timeout or pending; Γ ratios: the learned run's Γ over "
            "each baseline's.</p>"
            f"<table><tr>{head}</tr>\n" + "\n".join(body) + "</table></body></html>\n")
