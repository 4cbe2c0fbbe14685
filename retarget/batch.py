"""A batch of motion files retargeted on a ``hoap2_description.engine`` engine, with a manifest.

One task per file: the worker reads the file from its path, retargets it and returns the
outputs' bytes and the quality figures; **the driver** writes the outputs (atomically) and then
appends the file's line to ``manifest.jsonl`` in the output folder, flushed at once, so a batch
killed at any point keeps every file it finished. Each line (a JSON object, ``ManifestRecord``):

- ``path``, ``name``: the source as given and its file name; ``sha256``: its content's hash;
- ``settings_digest`` (sha256 of ``settings``, the options that change a result: marker set, with
  a marker-set file's own hash, units, axes, time window, rate, ``--accept-implausible``, format,
  ``--csv``) and ``settings`` themselves;
- ``status``: ``ok``, ``implausible`` (the plausibility gate refused it: ``output`` is null; or,
  with ``--accept-implausible``, it is written with its verdict) or ``failed`` (bad input, a
  crash, or a timeout: see ``message``);
- ``message`` (one line, "" when ok), ``output`` (the file written, or null), ``frames``,
  ``seconds`` (the task's wall time), ``quality`` (``QUALITY_FIGURES`` of the report, NaN as
  null; ``reasons``: the gate's), ``engine`` and ``versions`` (the worker's
  ``software_versions()``).

A rerun skips every file whose name, hash and settings digest have an ``ok`` or ``implausible``
line whose output (if any) is still there; ``force`` redoes everything. Failed files are tried
again. Lines cut short by a kill are ignored.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import tempfile
import threading
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from hoap2_description.engine import Engine, TaskResult
from hoap2_description.fileio import atomic_write_bytes, software_versions
from retarget.exceptions import source_line
from retarget.outputs import FORMAT_SUFFIXES, output_problem, write_output

MANIFEST_NAME = "manifest.jsonl"
MOTION_SUFFIXES = (".c3d", ".trc", ".bvh")
FileStatus = Literal["ok", "implausible", "failed"]
DONE_STATUSES = ("ok", "implausible")
QUALITY_FIGURES = ("lower_body_rms_mm", "lower_body_max_mm", "overall_rms_mm", "overall_max_mm",
                   "max_sliding_mm_s", "floor_penetration_mm", "jerk_rms", "mean_iterations",
                   "held_frames", "pelvis_over_ankles_m")
"""The report's figures kept in the manifest (units in their names; ``retarget.quality``)."""
HANG_VARIABLE = "HOAP2_RETARGET_TEST_HANG"
"""Tests only: a worker given the file of this name blocks, standing in for a file that hangs."""
HASH_CHUNK = 1 << 20


def motion_files(folder: Path) -> list[Path]:
    """The motion files directly in ``folder``, sorted by name."""
    return sorted(p for p in folder.iterdir()
                  if p.is_file() and p.suffix.lower() in MOTION_SUFFIXES)


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as stream:
        while chunk := stream.read(HASH_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def batch_settings(options: Mapping[str, Any], output_format: str, write_csv: bool
                   ) -> dict[str, Any]:
    """The settings that change a file's result: ``options`` (``retarget_motion``'s), with a
    marker-set file's content hash, plus the output format and ``write_csv``."""
    settings = {**options, "format": output_format, "csv": write_csv}
    markerset = options.get("markerset")
    if markerset is not None and Path(markerset).is_file():
        settings["markerset_sha256"] = file_sha256(Path(markerset))
    return settings


def settings_digest(settings: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class FileTask:
    """What a worker needs for one file: its path (which every worker must see), the output's
    file name, ``retarget_motion``'s options, the format and whether to add the CSV."""

    source: str
    output_name: str
    options: dict
    output_format: str
    write_csv: bool


@dataclass(frozen=True)
class FileResult:
    """A worker's answer: status, one-line message, the outputs' bytes by file name (empty when
    nothing is to be written), the report's figures, frames and the versions that made it."""

    status: FileStatus
    message: str
    outputs: dict[str, bytes]
    quality: dict[str, Any]
    frames: int
    versions: dict[str, str]


def retarget_task(task: FileTask) -> FileResult:
    """Retarget one file in a worker; bad input is a ``failed`` result, not an exception."""
    from hoap2_description.exceptions import Hoap2Error
    from retarget.exceptions import ImplausibleRetargetError
    from retarget.pipeline import retarget_motion

    if os.environ.get(HANG_VARIABLE) == Path(task.source).name:
        threading.Event().wait()
    try:
        run = retarget_motion(task.source, **task.options)
    except ImplausibleRetargetError as exc:
        return FileResult("implausible", source_line(task.source, exc), {},
                          quality_figures(exc.report), exc.report.frames,
                          exc.report.software_versions)
    except (Hoap2Error, OSError, ValueError, RuntimeError) as exc:  # RuntimeError: placo QP
        return FileResult("failed", source_line(task.source, exc), {}, {}, 0,
                          software_versions())
    with tempfile.TemporaryDirectory(prefix="retarget-") as folder:
        write_output(run.trajectory, Path(folder) / task.output_name, task.output_format,
                     task.write_csv)
        outputs = {p.name: p.read_bytes() for p in sorted(Path(folder).iterdir())}
    plausible = run.report.verdict.plausible
    return FileResult("ok" if plausible else "implausible", "" if plausible else
                      f"{task.source}: {run.report.verdict.summary()} (kept by "
                      "--accept-implausible)", outputs, quality_figures(run.report),
                      run.report.frames, run.report.software_versions)


def quality_figures(report) -> dict[str, Any]:
    """``QUALITY_FIGURES`` of a ``QualityReport`` (NaN as None) and the gate's reasons."""
    figures = {name: _finite_or_none(getattr(report, name)) for name in QUALITY_FIGURES}
    figures["reasons"] = list(report.verdict.reasons) if report.verdict else []
    return figures


def _finite_or_none(value):
    return value if not isinstance(value, float) or math.isfinite(value) else None


@dataclass
class ManifestRecord:
    """One file's line of ``manifest.jsonl`` (see the module docstring)."""

    path: str
    name: str
    sha256: str
    settings_digest: str
    status: FileStatus
    message: str
    output: str | None
    frames: int
    seconds: float
    quality: dict[str, Any] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    engine: str = ""
    versions: dict[str, str] = field(default_factory=dict)
    resumed: bool = False
    """Not stored: True when the line is an earlier run's, skipped by this one."""

    def to_json(self) -> str:
        line = asdict(self)
        del line["resumed"]
        return json.dumps(line, sort_keys=False)

    @property
    def refused(self) -> bool:
        """Implausible and not written: what makes a batch's exit status 3."""
        return self.status == "implausible" and self.output is None


def read_manifest(path: Path) -> dict[tuple[str, str, str], ManifestRecord]:
    """The last line of each (name, sha256, settings digest) in the manifest at ``path``
    (empty if there is none); lines that are not whole records (a kill mid-write) are
    skipped."""
    records = {}
    if not path.exists():
        return records
    names = set(ManifestRecord.__dataclass_fields__) - {"resumed"}
    for line in path.read_text(errors="replace").splitlines():
        try:
            fields = json.loads(line)
            record = ManifestRecord(**{k: v for k, v in fields.items() if k in names})
        except (json.JSONDecodeError, TypeError):
            continue
        records[record.name, record.sha256, record.settings_digest] = record
    return records


class Manifest:
    """``manifest.jsonl`` opened for appending: one flushed line per finished file."""

    def __init__(self, path: Path):
        self.path = path
        self._stream = None

    def __enter__(self) -> Manifest:
        ends_cut = self.path.exists() and self.path.stat().st_size > 0 and \
            not self.path.read_bytes().endswith(b"\n")
        self._stream = self.path.open("a", encoding="utf-8")
        if ends_cut:  # a line cut off by a kill: start the next one on its own line
            self._stream.write("\n")
        return self

    def __exit__(self, *exc_info) -> None:
        self._stream.close()

    def append(self, record: ManifestRecord) -> None:
        self._stream.write(record.to_json() + "\n")
        self._stream.flush()


@dataclass(frozen=True)
class PendingFile:
    source: Path
    sha256: str
    output: Path


@dataclass
class BatchPlan:
    """A batch resumed from its manifest: the files done before (their records, ``resumed``)
    and those to do."""

    folder: Path
    options: dict[str, Any]
    output_format: str
    write_csv: bool
    settings: dict[str, Any]
    digest: str
    resumed: list[ManifestRecord]
    pending: list[PendingFile]


def plan_batch(sources: Sequence[Path], folder: Path, options: Mapping[str, Any], *,
               output_format: str = "npz", write_csv: bool = False,
               force: bool = False) -> BatchPlan:
    """Which of ``sources`` are still to be retargeted into ``folder``: all with ``force``,
    else those without an ``ok`` or ``implausible`` manifest line for their name, content and
    settings whose output (if any) is still there."""
    settings = batch_settings(options, output_format, write_csv)
    digest = settings_digest(settings)
    done = {} if force else read_manifest(folder / MANIFEST_NAME)
    plan = BatchPlan(folder, dict(options), output_format, write_csv, settings, digest, [], [])
    for source in sources:
        sha256 = file_sha256(source)
        record = done.get((source.name, sha256, digest))
        if record is not None and record.status in DONE_STATUSES and (
                record.output is None or (folder / record.output).exists()):
            record.resumed = True
            plan.resumed.append(record)
        else:
            output = folder / f"{source.stem}{FORMAT_SUFFIXES[output_format]}"
            plan.pending.append(PendingFile(source, sha256, output))
    return plan


def run_batch(plan: BatchPlan, engine: Engine, *, timeout_s: float | None = None,
              progress: bool = True) -> list[ManifestRecord]:
    """Retarget ``plan``'s pending files on ``engine`` (entered by the caller), the largest
    first, each file's line appended to the manifest as its result arrives; returns every
    file's record (the resumed ones too), sorted by name. ``progress``: a tqdm bar on
    stderr."""
    plan.folder.mkdir(parents=True, exist_ok=True)
    # The largest files first (a file's size stands in for its solve time), so that the batch
    # does not end with one worker busy on a long file and the others idle.
    largest_first = sorted(plan.pending, key=lambda p: p.source.stat().st_size, reverse=True)
    # Absolute paths: a cluster's workers do not run in the driver's directory.
    by_key = {str(p.source.absolute()): p for p in largest_first}
    tasks = ((key, FileTask(key, p.output.name, plan.options, plan.output_format,
                            plan.write_csv)) for key, p in by_key.items())
    records = list(plan.resumed)
    results = engine.run(retarget_task, tasks, timeout_s=timeout_s)
    with Manifest(plan.folder / MANIFEST_NAME) as manifest:
        for result in _progress(results, len(plan.pending), progress):
            record = _record(by_key[result.key], result, plan, engine.name)
            manifest.append(record)
            records.append(record)
    return sorted(records, key=lambda r: r.name)


def _progress(results: Iterator[TaskResult], total: int, shown: bool) -> Iterator[TaskResult]:
    if not shown:
        return results
    from tqdm import tqdm

    return tqdm(results, total=total, unit="file", desc="retarget", file=sys.stderr)


def _record(item: PendingFile, result: TaskResult, plan: BatchPlan, engine: str
            ) -> ManifestRecord:
    """Write the outputs of a task's result (the driver's part) and make its manifest line."""
    source, folder = str(item.source), plan.folder
    record = ManifestRecord(source, item.source.name, item.sha256, plan.digest, "failed",
                            "", None, 0, round(result.seconds, 3), settings=plan.settings,
                            engine=engine)
    if result.status != "ok":
        record.message = f"{source}: {result.message}"
        return record
    answer: FileResult = result.value
    record.status, record.message, record.frames = answer.status, answer.message, answer.frames
    record.versions, record.quality = answer.versions, answer.quality
    try:
        for name, data in answer.outputs.items():
            atomic_write_bytes(folder / name, data)
    except OSError as exc:  # the real output's name, not the temporary file's
        target = folder / name
        problem = output_problem(target) or exc.strerror or type(exc).__name__
        record.status, record.message = "failed", f"{source}: cannot write {target}: {problem}"
        return record
    if answer.outputs:
        record.output = item.output.name
    return record


def exit_status(records: Sequence[ManifestRecord]) -> int:
    """1 if any file failed, else 3 if the gate refused any, else 0."""
    from hoap2_description.exitcodes import ExitCode

    if any(r.status == "failed" for r in records):
        return ExitCode.ERROR
    if any(r.refused for r in records):
        return ExitCode.IMPLAUSIBLE
    return ExitCode.SUCCESS


def summary_table(records: Sequence[ManifestRecord]) -> str:
    """The batch's table: per file its frames, figures and status."""
    lines = [f"{'file':<36}{'frames':>7}{'RMS mm':>8}{'max mm':>8}{'slide':>7}{'floor':>7}"
             f"{'s':>7}  status",
             f"{'':<36}{'':>7}{'(lower body, human)':>16}{'mm/s':>7}{'mm':>7}"]
    for r in records:
        status = ("FAILED" if r.status == "failed" else "IMPLAUSIBLE, not written" if r.refused
                  else f"-> {r.output}" + (" (implausible, kept)" if r.status == "implausible"
                                           else ""))
        if r.resumed:
            status += " (done before)"
        figures = [r.quality.get(name) for name in ("lower_body_rms_mm", "lower_body_max_mm",
                                                    "max_sliding_mm_s", "floor_penetration_mm")]
        numbers = "" if r.status == "failed" else f"{r.frames:7d}" + "".join(
            f"{_figure(value, 1):>8}" for value in figures[:2]) + f"{_figure(figures[2], 1):>7}" \
            + f"{_figure(figures[3], 2):>7}"
        seconds = "" if r.resumed else f"{r.seconds:7.1f}"
        lines.append(f"{r.name:<36}{numbers:<37}{seconds:>7}  {status}")
    counts = {status: sum(r.status == status for r in records)
              for status in ("ok", "implausible", "failed")}
    lines.append(f"{len(records)} files: " + ", ".join(f"{n} {s}" for s, n in counts.items())
                 + f"; {sum(r.resumed for r in records)} done before")
    return "\n".join(lines)


def _figure(value, decimals: int) -> str:
    return "-" if value is None else f"{value:.{decimals}f}"

