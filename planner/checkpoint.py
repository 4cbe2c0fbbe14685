"""The checkpoint store of a learning run: one directory per run and the state to continue.

Layout of ``out_dir`` (existing output directories must keep resuming, so it does not change):

    state.json            LearningState, the config (``LearningConfig.to_dict``), the source,
                          the job's identity (``job_identity``) and its wall time so far
    runs/NNN/log.npz      the run's SensorLog (metadata: cycle_start, cycle_length, scale)
    runs/NNN/executed.npz its cycle's coordinates and joint targets (and explored coordinates)
    runs/NNN/plan.npz, predictor.npz   the plan made from it and the predictor (episodes)
    runs/NNN/subspace.npz the subspace after the run;  next.npz: the coordinates run next
    runs/NNN/report.json  the report so far

A run is written to ``runs/NNN.partial`` and renamed, and then committed by rewriting
``state.json`` atomically: a run killed while saving is ignored and redone.

A checkpoint resumes only the job that made it: the same settings (a setting added to
``LearningConfig`` since it was written counts as the loop ran before it existed:
``LearningConfig.completed``) and the same identity (the source motion's content hash, the
robot, the eigenpose dimensions and embedding); anything else is refused, naming what differs.
A checkpoint written before identities were recorded is refused too (its settings may match
while its motion does not, and that cannot be told).
``CheckpointStore.clear`` removes a checkpoint to start over.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from eigenpose.subspace import ActionSubspace
from hoap2_description.fileio import atomic_write_bytes, load_archive, require, save_archive
from hoap2_description.sensors import SensorLog
from planner.config import LearningConfig
from planner.episode import Episode
from planner.exceptions import LearningError
from planner.plan import Plan
from planner.predictor import Predictor
from planner.runner import cycle_episode

STATE_FILE = "state.json"
RUNS_DIR = "runs"
CYCLE_KIND = "ExecutedCycle"
IDENTITY_FIELDS = ("motion", "robot", "dims", "embedding")
"""What a job is, beside its settings (``job_identity``)."""


def digest(*parts: bytes | np.ndarray | str) -> str:
    """sha256 (hex) of byte strings, text and arrays (their dtype, shape and bytes)."""
    hashed = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            array = np.ascontiguousarray(part)
            hashed.update(f"{array.dtype.str}{array.shape}".encode())
            part = array.tobytes()
        hashed.update(part.encode() if isinstance(part, str) else part)
    return hashed.hexdigest()


def job_identity(motion: str, robot: dict[str, Any], dims: int,
                 embedding: str) -> dict[str, Any]:
    """What a checkpoint must match beside the settings: ``motion``, the source motion's
    content hash (``digest``); ``robot``, its name ("sim") and parameters; ``dims``, the
    eigenpose dimensions; ``embedding``, the subspace's g(φ) ("rbf" / "spline")."""
    return {"motion": motion, "robot": dict(robot), "dims": int(dims), "embedding": embedding}


def check_output_directory(out_dir: str | Path) -> Path:
    """``out_dir`` as a Path if a job can write there (an existing directory, or one that can
    be created); ``LearningError`` naming it otherwise. Nothing is created."""
    path = Path(out_dir)
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        where = "is a file" if existing == path else f"is inside {existing}, a file"
        raise LearningError(f"output directory {path} {where}: expected a directory (new, or a "
                            "checkpoint to resume)")
    try:
        tempfile.TemporaryFile(dir=existing).close()
    except OSError as exc:
        raise LearningError(f"output directory {path}: cannot write in {existing} "
                            f"({exc.strerror or exc})") from None
    return path


@dataclass
class LearningState:
    """What a checkpoint holds to continue (everything else is recomputed from the runs).

    runs: one summary dict per committed run, in order.  stage: index into the schedule (−1
    while searching the start scale).  episodes_done: episodes completed at this stage.
    schedule: (scale, episodes) list once the start scale is known.  finished: the final run
    is done.  blend_factor: the runs' blend from home lasts this many times
    ``LearningConfig.transition_duration`` (doubled after a run falls in it).  plan_from: the
    run whose plan the next run executes (None: the initial cycle).
    invocation_wall_s: s of wall time of each invocation (``run``) of the job so far.
    """

    runs: list[dict[str, Any]] = field(default_factory=list)
    stage: int = -1
    episodes_done: int = 0
    schedule: list[tuple[float, int]] = field(default_factory=list)
    finished: bool = False
    blend_factor: float = 1.0
    plan_from: int | None = None
    invocation_wall_s: list[float] = field(default_factory=list)


class CheckpointStore:
    """The checkpoints in ``out_dir`` (see the module docstring); runs are read by index."""

    def __init__(self, out_dir: str | Path) -> None:
        self.out_dir = Path(out_dir)

    @property
    def state_path(self) -> Path:
        return self.out_dir / STATE_FILE

    @property
    def runs_dir(self) -> Path:
        return self.out_dir / RUNS_DIR

    def run_dir(self, index: int) -> Path:
        return self.runs_dir / f"{index:03d}"

    # ---------------------------------------------------------------- writing
    def commit(self, state: LearningState, settings: dict[str, Any], source: dict[str, Any],
               identity: dict[str, Any], report: dict[str, Any], *, sensor_log: SensorLog,
               coords: np.ndarray,
               q: np.ndarray, subspace: ActionSubspace, next_coords: np.ndarray,
               plan: Plan | None = None, predictor: Predictor | None = None,
               explored: np.ndarray | None = None) -> None:
        """Write the last run of ``state.runs`` and commit ``state``. ``settings``: the
        config's ``to_dict``; identity: ``job_identity``.  coords, q: the (L, n) cycle it
        executed and its (L, m) joints; explored: its perturbed coordinates, all cycles, if
        any.  subspace: the subspace after the run; next_coords: the coordinates to run next;
        plan, predictor: those made from the run, if any."""
        index = len(state.runs) - 1
        summary = state.runs[index]
        final = self.run_dir(index)
        staging = final.with_name(final.name + ".partial")
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)
        sensor_log.save(staging / "log.npz")
        save_archive(staging / "executed.npz", CYCLE_KIND,
                     {"coords": coords, "q": q,
                      **({} if explored is None else {"explored": explored})},
                     {"kind": summary["kind"], "scale": summary["scale"]})
        if plan is not None:
            plan.save(staging / "plan.npz")
            predictor.save(staging / "predictor.npz")
        subspace.save(staging / "subspace.npz")
        save_archive(staging / "next.npz", CYCLE_KIND, {"coords": next_coords}, {})
        atomic_write_bytes(staging / "report.json",
                           json.dumps(report, indent=1, default=_json).encode())
        shutil.rmtree(final, ignore_errors=True)
        staging.rename(final)
        self.save_state(state, settings, source, identity)

    def save_state(self, state: LearningState, settings: dict[str, Any], source: dict[str, Any],
                   identity: dict[str, Any]) -> None:
        """Replace ``state.json`` atomically (``commit`` does it after writing the run)."""
        saved = {"runs": state.runs, "stage": state.stage,
                 "episodes_done": state.episodes_done,
                 "schedule": state.schedule, "finished": state.finished,
                 "blend_factor": state.blend_factor, "plan_from": state.plan_from,
                 "invocation_wall_s": state.invocation_wall_s,
                 "config": settings, "source": source, "identity": identity}
        atomic_write_bytes(self.state_path, json.dumps(saved, indent=1, default=_json).encode())

    def clear(self) -> None:
        """Remove the checkpoint (``state.json`` and ``runs/``), to start over."""
        self.state_path.unlink(missing_ok=True)
        shutil.rmtree(self.runs_dir, ignore_errors=True)

    # ---------------------------------------------------------------- reading
    def load_state(self, settings: dict[str, Any],
                   identity: dict[str, Any]) -> LearningState | None:
        """The committed state, None if there is none; it must have been made with these
        ``settings`` (the config's ``to_dict``) and this ``identity`` (``job_identity``):
        ``LearningError`` naming what differs otherwise."""
        path = self.state_path
        if not path.exists():
            return None
        try:
            saved = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise LearningError(f"{path}: cannot read the checkpoint state ({exc})") from None
        start_over = (f"use another output directory (--out) for this job, or --restart to "
                      f"remove the checkpoint in {self.out_dir} and start over")
        if "identity" not in saved:
            raise LearningError(
                f"{path}: the checkpoint was written before checkpoints recorded the motion, "
                f"robot and eigenposes they learn, so whether it is this job's cannot be told; "
                f"{start_over}")
        differences = _differences("", saved["identity"], identity)
        # A setting added since the checkpoint was written takes the value the loop ran with
        # before it existed, so a checkpoint of the same job still resumes under a newer
        # LearningConfig, and one whose job ran otherwise than today's default is refused.
        recorded = LearningConfig.completed(saved.get("config", {}))
        if recorded != settings:
            differences.append("different settings (" + ", ".join(
                _differences("", recorded, settings)) + ")")
        if differences:
            was = saved.get("source", {})
            raise LearningError(
                f"{path}: the checkpoint is of another job (it learned "
                f"{was.get('path', was.get('kind', '?'))}): " + "; ".join(differences)
                + f"; {start_over}")
        return LearningState(saved["runs"], saved["stage"], saved["episodes_done"],
                             [tuple(s) for s in saved["schedule"]], saved["finished"],
                             saved["blend_factor"], saved["plan_from"],
                             saved["invocation_wall_s"])

    def runs(self) -> list[dict[str, Any]]:
        """The committed runs' summaries, as they are ([] before the first)."""
        path = self.state_path
        return json.loads(path.read_text())["runs"] if path.exists() else []

    def log(self, index: int) -> SensorLog:
        return SensorLog.load(self.run_dir(index) / "log.npz")

    def executed(self, index: int) -> dict[str, np.ndarray]:
        """Run ``index``'s ``executed.npz``: coords, q and, if it explored, explored."""
        path = self.run_dir(index) / "executed.npz"
        arrays, _ = load_archive(path, CYCLE_KIND)
        require(arrays, path, "coords")
        return arrays

    def executed_coords(self, index: int) -> np.ndarray:
        """The coordinates run ``index`` executed: its explored cycles if it had any, else
        its cycle."""
        arrays = self.executed(index)
        return arrays.get("explored", arrays["coords"])

    def episode(self, index: int, order: int, sensors: tuple[str, ...]) -> Episode | None:
        """Run ``index``'s ``cycle_episode`` (``order``: the predictor's), as learned from."""
        coords = self.executed_coords(index)
        sensor_log = self.log(index)
        return cycle_episode(sensor_log, coords, int(sensor_log.metadata["cycle_start"]),
                             order, sensors)

    def subspace(self, index: int) -> ActionSubspace:
        return ActionSubspace.load(self.run_dir(index) / "subspace.npz")

    def next_coords(self, index: int) -> np.ndarray:
        arrays, _ = load_archive(self.run_dir(index) / "next.npz", CYCLE_KIND)
        return arrays["coords"]

    def has_plan(self, index: int) -> bool:
        return (self.run_dir(index) / "plan.npz").exists()

    def plan(self, index: int) -> Plan:
        return Plan.load(self.run_dir(index) / "plan.npz")

    def predictor(self, index: int) -> Predictor:
        return Predictor.load(self.run_dir(index) / "predictor.npz")


def _differences(prefix: str, saved: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """"name: saved → now" for every key whose values differ (nested dicts by dotted name)."""
    out = []
    for key in sorted(set(saved) | set(now)):
        before, after = saved.get(key), now.get(key)
        if isinstance(before, dict) and isinstance(after, dict):
            out += _differences(f"{prefix}{key}.", before, after)
        elif before != after:
            out.append(f"{prefix}{key}: {_short(before)} in the checkpoint, {_short(after)} now")
    return out


def _short(value: Any) -> str:
    """A value for a message: hashes cut to 12 hex digits."""
    text = json.dumps(value, default=_json)
    return text[:13] + '…"' if isinstance(value, str) and len(value) == 64 else text


def _json(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")
