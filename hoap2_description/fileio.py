"""One on-disk format for every typed result of the toolkit: a NumPy ``.npz`` archive.

Each archive holds the dataclass's arrays under their field names, plus ``__kind__`` (the type's
name), ``__format_version__`` and ``__metadata__`` (a JSON document: parameters, software
versions, free-form provenance). Writing goes to a temporary file in the same folder which is
then renamed, so a crash or a bad input never leaves a half-written file behind.
"""

from __future__ import annotations

import functools
import io
import json
import os
import platform
import subprocess
import tempfile
import zipfile
from collections.abc import Mapping
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import numpy as np

from hoap2_description.exceptions import FileFormatError

FORMAT_VERSION = 1


def _plain_file_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


_PLAIN_FILE_MODE = _plain_file_mode()
"""mkstemp creates files 0600; outputs get the mode a plain open() would give them."""


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as out:
            out.write(data)
        os.chmod(tmp, _PLAIN_FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def save_archive(path: str | os.PathLike, kind: str, arrays: Mapping[str, np.ndarray],
                 metadata: Mapping[str, Any] | None = None) -> Path:
    """Save ``arrays`` and JSON ``metadata`` as one ``kind`` archive at ``path`` (atomically)."""
    path = Path(path)
    if path.suffix != ".npz":
        raise FileFormatError(f"{path}: expected a file name ending in .npz")
    buffer = io.BytesIO()
    np.savez_compressed(
        buffer,
        __kind__=np.array(kind),
        __format_version__=np.array(FORMAT_VERSION),
        __metadata__=np.array(json.dumps(dict(metadata or {}), default=_json_default)),
        **{name: np.asarray(value) for name, value in arrays.items()},
    )
    return atomic_write_bytes(path, buffer.getvalue())


ZIP_MAGIC = b"PK\x03\x04"
"""The first bytes of every ``.npz``: a zip archive's first local file header."""


def load_archive(path: str | os.PathLike, kind: str) -> tuple[dict[str, np.ndarray], dict]:
    """Load a ``kind`` archive: (arrays by name, metadata). Errors name the file and the field."""
    path = Path(path)
    with path.open("rb") as stream:  # FileNotFoundError / IsADirectoryError pass through as is
        if stream.read(len(ZIP_MAGIC)) != ZIP_MAGIC:
            raise FileFormatError(f"{path}: not a .npz (zip) archive")
    contents = _read_members(path)
    for field in ("__kind__", "__format_version__", "__metadata__"):
        if field not in contents:
            raise FileFormatError(f"{path}: missing field '{field}'; not a hoap2 archive")
    found = str(contents.pop("__kind__"))
    if found != kind:
        raise FileFormatError(f"{path}: field '__kind__' is '{found}', expected '{kind}'")
    version = contents.pop("__format_version__")
    if version.shape != () or version.dtype.kind not in "iu":
        raise FileFormatError(f"{path}: field '__format_version__' is {version!r}, expected an "
                              "integer")
    if int(version) > FORMAT_VERSION:
        raise FileFormatError(
            f"{path}: field '__format_version__' is {int(version)}, this toolkit reads up to "
            f"{FORMAT_VERSION}"
        )
    try:
        metadata = json.loads(str(contents.pop("__metadata__")))
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"{path}: field '__metadata__' is not valid JSON ({exc})") from None
    if not isinstance(metadata, dict):
        raise FileFormatError(f"{path}: field '__metadata__' is a JSON {type(metadata).__name__},"
                              " expected an object")
    return contents, metadata


def _read_members(path: Path) -> dict[str, np.ndarray]:
    """Every array of a zip archive, naming the member that cannot be read."""
    try:
        archive = np.load(path, allow_pickle=False)
    except zipfile.BadZipFile:
        raise FileFormatError(f"{path}: truncated or damaged .npz archive (the zip directory at "
                              "the end of the file is missing or unreadable)") from None
    except Exception as exc:
        raise FileFormatError(f"{path}: damaged .npz archive ({exc})") from exc
    contents = {}
    with archive:
        for name in archive.files:
            try:
                contents[name] = archive[name]
            except Exception as exc:  # CRC mismatch, cut-off data, a bad .npy header, a pickle
                problem = ("holds pickled Python objects, expected a plain array"
                           if "allow_pickle" in str(exc) else f"is truncated or damaged ({exc})")
                raise FileFormatError(f"{path}: field '{name}' {problem}") from exc
    return contents


def require(arrays: Mapping[str, np.ndarray], path: str | os.PathLike, *fields: str) -> None:
    """Raise ``FileFormatError`` naming the first of ``fields`` missing from a loaded archive."""
    for field in fields:
        if field not in arrays:
            raise FileFormatError(f"{path}: missing field '{field}'")


RESULT_PACKAGES = ("numpy", "scipy", "mujoco", "placo", "pin", "casadi", "ezc3d")
"""The distributions whose versions change the figures (``requirements.lock`` pins them)."""

PROJECT = "hoap2-eigenpose"


@functools.cache
def _software_versions() -> dict[str, str]:
    versions = {PROJECT: _installed_version(PROJECT)}
    commit = _git_commit(Path(__file__).resolve().parents[1])
    if commit is not None:
        versions["git_commit"] = commit
    versions["python"] = platform.python_version()
    versions.update((dist, _installed_version(dist)) for dist in RESULT_PACKAGES)
    return versions


def software_versions() -> dict[str, str]:
    """What produced a result, for recording in outputs: the project's version, its git commit
    (``git_commit``, 12 hex digits, with ``-dirty`` when tracked files differ from it; left out
    outside a git checkout), the Python version and the version of each of
    ``RESULT_PACKAGES`` ("not installed" if missing). Read once per process."""
    return dict(_software_versions())


def software_versions_line(versions: Mapping[str, str] | None = None) -> str:
    """One line naming ``versions`` (default: this process's ``software_versions()``), for
    the top of a benchmark's output and the foot of a printed report."""
    versions = dict(software_versions() if versions is None else versions)
    project = f"{PROJECT} {versions.pop(PROJECT, '?')}"
    if "git_commit" in versions:
        project += f" (git {versions.pop('git_commit')})"
    return "versions: " + ", ".join([project, *(f"{k} {v}" for k, v in versions.items())])


def _installed_version(dist: str) -> str:
    try:
        found = importlib_metadata.distribution(dist)
    except importlib_metadata.PackageNotFoundError:
        return "not installed"
    return _metadata_version(found)


def _metadata_version(distribution: importlib_metadata.Distribution) -> str:
    """The ``Version`` header of a distribution's metadata. ``Distribution.version`` parses the
    whole file as an e-mail message, README included (MuJoCo's is 230 kB): 40 ms of a one-file
    ``retarget``; the headers end at the first blank line."""
    text = distribution.read_text("METADATA") or distribution.read_text("PKG-INFO") or ""
    for line in text.splitlines():
        if not line:
            break
        name, colon, value = line.partition(":")
        if colon and name.lower() == "version":
            return value.lstrip(" \t")  # as the e-mail parser reads a header's value
    return distribution.version


def _git_commit(root: Path) -> str | None:
    """HEAD of the checkout at ``root`` (None if ``root`` is not one or git is unavailable)."""
    if not (root / ".git").exists():  # an installed copy, not a checkout: nothing to ask git
        return None
    try:
        commit = _git(root, "rev-parse", "--short=12", "HEAD")
        dirty = _git(root, "status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return commit + ("-dirty" if dirty else "")


def _git(root: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                          check=True, timeout=10).stdout.strip()


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot store {type(value).__name__} in metadata")
