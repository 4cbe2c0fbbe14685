"""The checkpoint store of a learning run: one directory per run and the state to continue.

Layout of ``out_dir`` (existing output directories must keep resuming, so it does not change):

    state.json            LearningState, the config (``LearningConfig.to_dict``), the source
    runs/NNN/log.npz      the run's SensorLog (metadata: cycle_start, cycle_length, scale)
    runs/NNN/executed.npz its cycle's coordinates and joint targets (and explored coordinates)
    runs/NNN/plan.npz, predictor.npz   the plan made from it and the predictor (episodes)
    runs/NNN/subspace.npz the subspace after the run;  next.npz: the coordinates run next
    runs/NNN/report.json  the report so far

A run is written to ``runs/NNN.partial`` and renamed, and then committed by rewriting
``state.json`` atomically: a run killed while saving is ignored and redone.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from eigenpose.subspace import ActionSubspace
from hoap2_description.fileio import atomic_write_bytes, load_archive, require, save_archive
from hoap2_description.sensors import SensorLog
from planner.episode import Episode
from planner.exceptions import LearningError
from planner.plan import Plan
from planner.predictor import Predictor
from planner.runner import cycle_episode

STATE_FILE = "state.json"
RUNS_DIR = "runs"
CYCLE_KIND = "ExecutedCycle"


@dataclass
class LearningState:
    """What a checkpoint holds to continue (everything else is recomputed from the runs).

    runs: one summary dict per committed run, in order.  stage: index into the schedule (−1
    while searching the start scale).  episodes_done: episodes completed at this stage.
    schedule: (scale, episodes) list once the start scale is known.
    """

    runs: list[dict[str, Any]] = field(default_factory=list)
    stage: int = -1
    episodes_done: int = 0
    schedule: list[tuple[float, int]] = field(default_factory=list)
    finished: bool = False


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
               report: dict[str, Any], *, sensor_log: SensorLog, coords: np.ndarray,
               q: np.ndarray, subspace: ActionSubspace, next_coords: np.ndarray,
               plan: Plan | None = None, predictor: Predictor | None = None,
               explored: np.ndarray | None = None) -> None:
        """Write the last run of ``state.runs`` and commit ``state``. ``settings``: the
        config's ``to_dict``.  coords, q: the (L, n) cycle it executed and its (L, m) joints;
        explored: its perturbed coordinates, all cycles, if any.  subspace: the subspace
        after the run; next_coords: the coordinates to run next; plan, predictor: those made
        from the run, if any."""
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
        saved = {"runs": state.runs, "stage": state.stage,
                 "episodes_done": state.episodes_done,
                 "schedule": state.schedule, "finished": state.finished,
                 "config": settings, "source": source}
        atomic_write_bytes(self.state_path, json.dumps(saved, indent=1, default=_json).encode())

    # ---------------------------------------------------------------- reading
    def load_state(self, settings: dict[str, Any]) -> LearningState | None:
        """The committed state, None if there is none; ``settings`` (the config's
        ``to_dict``) must be those it was made with."""
        path = self.state_path
        if not path.exists():
            return None
        try:
            saved = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise LearningError(f"{path}: cannot read the checkpoint state ({exc})") from None
        if saved.get("config") != settings:
            raise LearningError(
                f"{path}: the checkpoint was made with different settings; use another "
                "output directory (or delete it) to start afresh")
        return LearningState(saved["runs"], saved["stage"], saved["episodes_done"],
                             [tuple(s) for s in saved["schedule"]], saved["finished"])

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


def _json(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")
