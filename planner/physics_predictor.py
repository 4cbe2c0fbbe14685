"""``PhysicsPredictor``: ``--predictor physics``, a whole-cycle predictor (``CyclePredictor``)
that rolls the HOAP-2's own physics forward, with a learned residual on top.

- **The model** is the predictor's own nominal MuJoCo HOAP-2 (``planner.physics_model``,
  coarse by default), its friction, servo gains, masses and delay identified from the robot's
  logged runs (``planner.identification``).
- **A prediction** continues a recorded run: the context (the ``Episode`` so far) is found in
  the logs the predictor was fitted on; the state at its end is estimated from what the robot
  reported (``PhysicsModel.estimate_state``); each candidate cycle ([φ, r, h…] per command) is
  decoded into joint targets as the runner decodes a run (``runner_decoder``: the subspace's
  postures, home for the other joints, and the balance filter where it is on; the candidates
  on worker processes, ``planner.decode_pool``), delayed, turned into the servos' control and
  rolled forward, all candidates in one ``mujoco.rollout``.
- **The residual**: the model's error on the gyro (measured − predicted, over each recorded
  cycle, predicted from the cycle's start) is learned by a step ``Predictor`` (TD-RBF or NARX)
  with the executed coordinates as its actions; a prediction adds its closed-loop rollout from
  the context's own errors, bounded per axis by the largest error it was fitted on (a step
  model rolled out over a cycle can diverge: TD-RBF's reached 10¹³ rad/s on a ``sim-gap:1``
  run). ``residual=None``: the physics alone.

Not a step ``Predictor``: the thesis's greedy search asks for one-step predictions of K
candidate phases from a history of readings, and this model's state is the robot's, not the
readings. ``LearningConfig`` therefore accepts ``predictor="physics"`` only with the
whole-cycle search. ``one_step`` predicts each recorded row from the state estimated one row
before, for the one-step figures of ``bench/predictor.py``.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from eigenpose.subspace import ActionSubspace
from hoap2_description.fileio import save_archive, software_versions
from hoap2_description.sensors import SensorLog
from hoap2_description.walk import slice_log
from planner.decode_pool import DecodePool
from planner.episode import SENSOR_COLUMNS, Episode
from planner.exceptions import InvalidEpisodeError, NotFittedError
from planner.identification import Identification, IdentificationOptions, Identifier
from planner.physics_model import EstimatedState, PhysicsModel
from planner.predictor import Predictor
from sim.model import ServoGains

if TYPE_CHECKING:
    from planner.runner import Runner, RunTargets

Decoder = Callable[[np.ndarray], np.ndarray]
"""(L, n) cycle coordinates → (L, 25) joint targets, rad, canonical order, as commanded."""

GYRO_COLUMNS = 3
ENSEMBLE_TILT = 0.0
"""rad: a prediction may be the mean of five rollouts, from the estimated state and from it
tilted this far four ways (a walk replayed open loop is sensitive to its start). With the trunk
tilt estimated to 0.27° RMS (the loaded pads' depth in the floor) one rollout predicts as well
(sim-gap:0, closed-loop error / RMS y: 0.41 with one, 0.43 with 1° tilts) at a fifth of the
physics per candidate (docs/experiments/2026-12-17-predictor-pitch.md), so the default is 0."""
KIND = "PhysicsPredictor"


def runner_decoder(runner: Runner, subspace: ActionSubspace) -> Decoder:
    """Decode a cycle as ``runner`` runs it in ``subspace``: a run of the cycle repeated three
    times (after the hold and the blend), of which the middle cycle's commanded targets are
    the cycle's (so that a balance filter, which looks ahead and behind, sees it between
    copies of itself, as in the repeated cycles of an episode); the filter solves that cycle's
    rows alone (``run_targets``'s ``balanced_cycle``)."""
    return _run_decoder(runner, subspace, lambda t: slice(t.cycle_start + t.cycle_length,
                                                          t.cycle_start + 2 * t.cycle_length),
                        n_cycles=3, balanced_cycle=1)


def runner_entry_decoder(runner: Runner, subspace: ActionSubspace) -> Decoder:
    """Decode how ``runner`` enters a cycle in ``subspace`` from rest: the (C + L, 25) targets
    of a run's hold, its blend into the cycle's first posture and its first cycle (of a run of
    two, so that the filter looks ahead into the second), the filter solving all of them."""
    return _run_decoder(runner, subspace, lambda t: slice(0, t.cycle_start + t.cycle_length),
                        n_cycles=2, balanced_cycle=0, from_start=True)


def _run_decoder(runner: Runner, subspace: ActionSubspace,
                 kept: Callable[[RunTargets], slice], **run: Any) -> Decoder:
    """A cycle's run in ``subspace`` (``Runner.joint_targets`` with ``run``), its rows
    ``kept``."""
    names = tuple(subspace.model.joint_names)

    def decode(coords: np.ndarray) -> np.ndarray:
        coords = np.asarray(coords, dtype=float)
        targets = runner.joint_targets(names, subspace.to_joints(coords),
                                       runner.cycle_contacts(coords), **run)
        return targets.targets[kept(targets)]

    return decode


class PhysicsPredictor:
    """The physics predictor (module docstring).

    model: its ``PhysicsModel`` (default: the coarse one with the nominal gains).
    residual: the step ``Predictor`` of the gyro error (unfitted), or None.
    identification: ``IdentificationOptions``; identify: whether ``fit`` identifies the
    model's parameters (off: the nominal ones, or those set on ``model``).
    ensemble_tilt: rad; a prediction is the mean of rollouts from the estimated state and from
    it tilted by this angle four ways (``ENSEMBLE_TILT``); 0: the estimated state alone.
    decode_workers: processes the candidates of a prediction are decoded on
    (``planner.decode_pool``; default: the CPUs available).
    After ``fit``, ``decode`` turns a cycle into the targets of a steady cycle and
    ``decode_entry`` (if given) into those of a run's entry into it (``runner_entry_decoder``).
    """

    kind = "physics"

    def __init__(self, model: PhysicsModel | None = None, residual: Predictor | None = None,
                 identification: IdentificationOptions | None = None,
                 identify: bool = True, ensemble_tilt: float = ENSEMBLE_TILT,
                 decode_workers: int | None = None) -> None:
        self.model = model or PhysicsModel()
        self.ensemble_tilt = float(ensemble_tilt)
        self.residual = residual
        self.identification_options = identification or IdentificationOptions()
        self.identify = identify
        self.identification: Identification | None = None
        self.decode: Decoder | None = None
        self.decode_entry: Decoder | None = None
        self.decode_pool = DecodePool(decode_workers)
        self.logs: list[tuple[SensorLog, np.ndarray]] = []
        self.fit_info: dict[str, Any] = {}
        # (3,) rad/s: the largest gyro error per axis the residual was fitted on
        self.residual_bound = np.zeros(GYRO_COLUMNS)

    @classmethod
    def for_gains(cls, kp: float, kv: float, command_period: float = 0.01, *,
                  coarse: bool = True, residual: Predictor | None = None,
                  **options: Any) -> PhysicsPredictor:
        return cls(PhysicsModel(ServoGains(kp=kp, kv=kv), command_period, coarse),
                   residual, **options)

    @property
    def order(self) -> int:
        """The context rows a prediction needs: the residual's order (1 without one)."""
        return 1 if self.residual is None else self.residual.order

    @property
    def is_fitted(self) -> bool:
        return self.decode is not None and bool(self.logs)

    # ---------------------------------------------------------------- fitting
    def fit(self, runs: Sequence[tuple[SensorLog, Episode]], decode: Decoder,
            decode_entry: Decoder | None = None) -> PhysicsPredictor:
        """Fit on recorded runs, each (log, episode): the log with the runner's ``cycle_start``
        and ``cycle_length`` in its metadata, the episode its ``planner.runner.cycle_episode``
        (``actions[t]``: the coordinates of row ``cycle_start + t + 1``), which ends where the
        robot fell, as the rows used do. Identifies the parameters (``identify``), then fits
        the residual on every recorded cycle. ``decode``: how cycles become targets
        (``runner_decoder``); ``decode_entry``: how a run enters them from rest
        (``runner_entry_decoder``; None: ``predict_entries`` cannot)."""
        if not runs:
            raise InvalidEpisodeError("no runs to fit the physics predictor on")
        self.logs = []
        for k, (log, episode) in enumerate(runs):
            self.add_run(log, episode, k)
        self.decode, self.decode_entry = decode, decode_entry
        started = time.perf_counter()
        if self.identify:
            self.identification = Identifier(self.model, self.identification_options).identify(
                [log for log, _ in self.logs])
        identified = time.perf_counter() - started
        if self.residual is not None:
            errors = self._error_episodes()
            self.residual.fit(errors)
            self.residual_bound = np.max([np.abs(e.states).max(axis=0) for e in errors],
                                         axis=0)
        self.fit_info = {"identification_s": identified,
                         "residual_s": time.perf_counter() - started - identified,
                         "parameters": self.model.parameters.to_dict(),
                         "runs": len(self.logs)}
        return self

    def add_run(self, log: SensorLog, episode: Episode, index: int | None = None) -> None:
        """Keep a recorded run (as ``fit``'s) for the contexts of later predictions, without
        refitting: its rows up to its episode's end."""
        what = "the run" if index is None else f"run {index}"
        if "cycle_start" not in log.metadata or "cycle_length" not in log.metadata:
            raise InvalidEpisodeError(f"{what}'s log has no cycle_start / cycle_length "
                                      "metadata (the runner's)")
        stop = int(log.metadata["cycle_start"]) + len(episode) + 1
        if stop > len(log):
            raise InvalidEpisodeError(f"{what}'s episode has {len(episode)} rows, more than "
                                      "its log's cycle part")
        self.logs.append((slice_log(log, 0, stop), episode))

    def _error_episodes(self) -> list[Episode]:
        """The model's gyro error over each recorded cycle, predicted from the cycle's start,
        paired with the executed coordinates (``Episode``'s alignment)."""
        episodes = []
        for log, episode in self.logs:
            start, length = int(log.metadata["cycle_start"]), int(log.metadata["cycle_length"])
            for begin in range(start, len(log) - length + 1, length):
                gyro, _ = self.model.replay(log, begin - 1, log.q_cmd[begin:begin + length])
                error = log.gyro[begin:begin + length] - gyro[0]
                actions = episode.actions[begin - start:begin - start + length - 1]
                episodes.append(Episode(error[:len(actions)], actions, SENSOR_COLUMNS["gyro"]))
        if not episodes:
            raise InvalidEpisodeError("no run recorded a whole cycle to fit the residual on")
        return episodes

    def save(self, path: str | os.PathLike) -> Path:
        """The identified model and the fit's summary (kind "PhysicsPredictor"); the residual
        and the runs are not kept: the learning loop fits them again."""
        return save_archive(path, KIND, {}, {**self.describe(),
                                             "software_versions": software_versions()})

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "coarse": self.model.coarse,
                "physics_dt": self.model.physics_dt,
                "parameters": self.model.parameters.to_dict(),
                "identification": None if self.identification is None
                else self.identification.to_dict(),
                "residual": None if self.residual is None else self.residual.describe(),
                "fit": dict(self.fit_info)}

    # ---------------------------------------------------------------- prediction
    def locate(self, context: Episode) -> tuple[SensorLog, Episode, int]:
        """The fitted run whose readings end the context, and the row of its last state."""
        self.require_fitted()
        last = context.states[-1]
        width = len(last)
        for log, episode in self.logs:
            readings = np.hstack([log.gyro, log.foot_forces])[:, :width]
            rows = np.flatnonzero(np.all(readings == last, axis=1))
            for row in rows[::-1]:
                span = min(len(context), row + 1)
                if np.array_equal(readings[row + 1 - span:row + 1], context.states[-span:]):
                    return log, episode, int(row)
        raise InvalidEpisodeError("the context is not the end of a run the physics predictor "
                                  "was fitted on: fit it on the run's log first")

    def predict_cycles(self, context: Episode, cycles: Sequence[np.ndarray]) -> list[np.ndarray]:
        """``CyclePredictor``: K × (L_k, S) predicted readings after each command of each
        candidate, in the columns of ``context.states`` (gyro rad/s, then foot forces N)."""
        return self.predict_cycles_from([context], cycles)[0]

    def predict_cycles_from(self, contexts: Sequence[Episode], cycles: Sequence[np.ndarray]
                            ) -> list[list[np.ndarray]]:
        """``MultiContextCyclePredictor``: ``predict_cycles`` from each of ``contexts``, the
        candidates decoded once (decoding, the balance filter's solve, costs about nine times
        a candidate's rollout)."""
        return [readings for readings, _ in self.predict_cycles_travelled(contexts, cycles)]

    def predict_cycles_travelled(self, contexts: Sequence[Episode],
                                 cycles: Sequence[np.ndarray]
                                 ) -> list[tuple[list[np.ndarray], list[np.ndarray]]]:
        """``TravelReportingCyclePredictor``: for each of ``contexts``, ``predict_cycles``'s
        readings and K (L_k, 2) paths of the model's trunk over each candidate, m after each
        command, forward and left of where it was at the context's end, in its heading then."""
        located = [self.locate(context) for context in contexts]
        decoded = self.decode_pool.map(self.decode, [np.asarray(c, dtype=float) for c in cycles])
        return [self._predict_targets(log, row, decoded, context, cycles)
                for (log, _, row), context in zip(located, contexts, strict=True)]

    def predict_entries(self, context: Episode, cycles: Sequence[np.ndarray]
                        ) -> list[np.ndarray]:
        """``EntryCyclePredictor``: K × (L_k, S) predicted readings over each candidate's first
        cycle as a run enters it from rest (``decode_entry``: the hold, the blend into its
        first posture, then the cycle), from the robot at rest at home at the start of the
        latest run fitted on, in the columns of ``context.states``; the physics alone."""
        self.require_fitted()
        if self.decode_entry is None:
            raise NotFittedError("the physics predictor was fitted without decode_entry: it "
                                 "cannot predict how a run enters a cycle")
        cycles = [np.asarray(c, dtype=float) for c in cycles]
        log = self.logs[-1][0]
        entries = self.decode_pool.map(self.decode_entry, cycles)
        # the run's first command (home, the hold's) is the log's first row's
        predicted = self.predict_targets(log, 0, [e[1:] for e in entries],
                                         width=context.states.shape[1])
        return [p[len(p) - len(c):] for p, c in zip(predicted, cycles, strict=True)]

    def predict_targets(self, log: SensorLog, row: int, targets: Sequence[np.ndarray],
                        context: Episode | None = None,
                        cycles: Sequence[np.ndarray] | None = None,
                        width: int | None = None) -> list[np.ndarray]:
        """The readings after each of K (L_k, 25) target sequences sent after ``log``'s row
        ``row``; with a residual, ``context`` and the (L_k, n) ``cycles`` the targets decode
        (the residual's actions). ``width``: the reading columns kept (default: the context's,
        else the gyro's)."""
        return self._predict_targets(log, row, targets, context, cycles, width)[0]

    def _predict_targets(self, log: SensorLog, row: int, targets: Sequence[np.ndarray],
                         context: Episode | None = None,
                         cycles: Sequence[np.ndarray] | None = None,
                         width: int | None = None) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """``predict_targets``'s readings, and K (L_k, 2) paths of the model's trunk over each
        target sequence, m after each command, forward and left of where it was at ``row``, in
        its heading there (the estimated state's: heading 0)."""
        if not targets:
            return [], []
        if width is None:
            width = GYRO_COLUMNS if context is None else context.states.shape[1]
        model = self.model
        state = model.estimate_state(log, row)
        starts = np.array([model.initial_state(s) for s in self._ensemble(state)])
        lengths = [len(t) for t in targets]
        longest = max(lengths)
        controls = np.zeros((len(targets), longest, targets[0].shape[1]))
        for k, sequence in enumerate(targets):
            ctrl, _ = model.setpoint_ramp(model.delayed(state.pending, sequence), state.act)
            controls[k, :len(sequence)] = ctrl
        members = len(starts)
        gyro, feet = model.rollout(np.tile(starts, (len(targets), 1)),
                                   np.repeat(controls, members, axis=0))
        # (K · members, T, ·) → the members' mean per candidate
        readings = np.concatenate([gyro + model.gyro_bias(log), feet], axis=2)
        predicted = readings.reshape(len(targets), members, longest, -1).mean(axis=1)[..., :width]
        out = [predicted[k, :lengths[k]].copy() for k in range(len(targets))]
        trunk = model.last_trunk_xy.reshape(len(targets), members, longest, 2).mean(axis=1)
        paths = [trunk[k, :lengths[k]] - state.qpos[:2] for k in range(len(targets))]
        if self.residual is not None and context is not None and cycles is not None:
            for k, cycle in enumerate(cycles):
                out[k][:, :GYRO_COLUMNS] += np.clip(
                    self._residual_rollout(log, row, context, cycle), -self.residual_bound,
                    self.residual_bound)
        return out, paths

    def _ensemble(self, state: EstimatedState) -> list[EstimatedState]:
        """The estimated state and, with ``ensemble_tilt``, the same with the trunk tilted by
        that angle forward, back, left and right: the estimate's typical tilt error."""
        if self.ensemble_tilt <= 0:
            return [state]
        out = [state]
        attitude = Rotation.from_quat(state.qpos[3:7], scalar_first=True)
        for axis in np.vstack([np.eye(3)[:2], -np.eye(3)[:2]]):
            qpos = state.qpos.copy()
            qpos[3:7] = (Rotation.from_rotvec(axis * self.ensemble_tilt) * attitude).as_quat(
                scalar_first=True)
            out.append(dataclasses.replace(state, qpos=qpos))
        return out

    def _residual_rollout(self, log: SensorLog, row: int, context: Episode,
                          cycle: np.ndarray) -> np.ndarray:
        """(L, 3) the residual's closed-loop gyro error along ``cycle``, from the context's
        own recent errors (the model's replay of the last ``order`` rows)."""
        residual = self.residual
        order = residual.order
        start = max(row - order, 0)
        gyro, _ = self.model.replay(log, start, log.q_cmd[start + 1:row + 1])
        errors = log.gyro[start + 1:row + 1] - gyro[0]
        errors = np.vstack([np.zeros((order - len(errors), GYRO_COLUMNS)), errors])
        past = context.actions[len(context) - order:len(context) - 1]
        if len(past) < order - 1:
            past = np.vstack([np.repeat(cycle[:1], order - 1 - len(past), axis=0), past])
        return residual.rollout(errors, past, cycle, warn=False).states

    def one_step(self, log: SensorLog, rows: np.ndarray) -> np.ndarray:
        """(R, 3) the gyro at each of ``rows`` predicted from the state estimated one row
        before, with the command sent (the physics alone)."""
        targets = [log.q_cmd[r:r + 1] for r in rows]
        out = []
        for r, t in zip(rows, targets, strict=True):
            out.append(self.predict_targets(log, int(r) - 1, [t])[0][0])
        return np.array(out)

    def require_fitted(self) -> None:
        if not self.is_fitted:
            raise NotFittedError("the physics predictor is not fitted; call fit(runs, decode)")

    def close(self) -> None:
        """Stop the decoding workers (``DecodePool.close``; a later prediction forks new
        ones)."""
        self.decode_pool.close()
