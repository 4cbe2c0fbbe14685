import json
import platform
import stat
import subprocess
import zipfile
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np
import pytest

from hoap2_description.exceptions import FileFormatError
from hoap2_description.fileio import (
    FORMAT_VERSION,
    RESULT_PACKAGES,
    _git_commit,
    _metadata_version,
    atomic_write_bytes,
    load_archive,
    require,
    save_archive,
    software_versions,
    software_versions_line,
)


@pytest.fixture
def archive(tmp_path):
    arrays = {"q": np.arange(12.0).reshape(4, 3), "names": np.array(["a", "b", "c"])}
    return save_archive(tmp_path / "thing.npz", "Thing", arrays,
                        {"seed": np.int64(3), "scale": np.float32(0.5), "path": tmp_path,
                         "vector": np.array([1.0, 2.0])})


def _write_npz(path, **fields):
    np.savez(path, **{"__kind__": np.array("Thing"), "__format_version__": np.array(1),
                      "__metadata__": np.array("{}"), **fields})
    return path


def test_round_trip_keeps_arrays_and_metadata(archive, tmp_path):
    arrays, metadata = load_archive(archive, "Thing")
    assert set(arrays) == {"q", "names"}
    np.testing.assert_array_equal(arrays["q"], np.arange(12.0).reshape(4, 3))
    assert list(arrays["names"]) == ["a", "b", "c"]
    assert metadata == {"seed": 3, "scale": 0.5, "path": str(tmp_path), "vector": [1.0, 2.0]}


def test_a_file_of_another_kind_is_refused(archive):
    with pytest.raises(FileFormatError, match=r"thing\.npz: field '__kind__' is 'Thing', "
                                              r"expected 'Other'"):
        load_archive(archive, "Other")


def test_a_newer_format_version_is_refused(tmp_path):
    path = tmp_path / "new.npz"
    np.savez(path, __kind__=np.array("Thing"), __format_version__=np.array(FORMAT_VERSION + 1),
             __metadata__=np.array("{}"))
    with pytest.raises(FileFormatError, match=rf"new\.npz: field '__format_version__' is "
                                              rf"{FORMAT_VERSION + 1}"):
        load_archive(path, "Thing")


def test_a_plain_npz_is_not_a_hoap2_archive(tmp_path):
    path = tmp_path / "plain.npz"
    np.savez(path, q=np.zeros(3))
    with pytest.raises(FileFormatError, match=r"plain\.npz: missing field '__kind__'"):
        load_archive(path, "Thing")


def test_require_names_the_missing_field(archive):
    arrays, _ = load_archive(archive, "Thing")
    require(arrays, archive, "q", "names")
    with pytest.raises(FileFormatError, match=r"thing\.npz: missing field 'rate'"):
        require(arrays, archive, "q", "rate")


@pytest.mark.parametrize("content", [b"", b"time,q\n0,1\n", b"\x93NUMPY\x01\x00"])
def test_a_file_that_is_not_a_zip_says_so(tmp_path, content):
    path = tmp_path / "text.npz"
    path.write_bytes(content)
    with pytest.raises(FileFormatError, match=r"text\.npz: not a \.npz \(zip\) archive$"):
        load_archive(path, "Thing")


def test_a_truncated_archive_says_so(archive):
    data = archive.read_bytes()
    for cut in (10, len(data) // 2, len(data) - 1):
        archive.write_bytes(data[:cut])
        with pytest.raises(FileFormatError, match=r"thing\.npz: truncated or damaged"):
            load_archive(archive, "Thing")


def test_a_damaged_member_is_named(tmp_path):
    path = tmp_path / "damaged.npz"
    with zipfile.ZipFile(path, "w") as out:  # stored, not compressed: flip a byte of its data
        out.writestr("q.npy", b"x" * 200)
    data = bytearray(path.read_bytes())
    data[60] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(FileFormatError, match=r"damaged\.npz: field 'q' is truncated or damaged"):
        load_archive(path, "Thing")


def test_pickled_objects_are_refused_by_field(tmp_path):
    path = _write_npz(tmp_path / "pickle.npz", obj=np.array([{"a": 1}], dtype=object))
    with pytest.raises(FileFormatError, match=r"pickle\.npz: field 'obj' holds pickled"):
        load_archive(path, "Thing")


@pytest.mark.parametrize(("text", "problem"), [("{not json", "is not valid JSON"),
                                               ("[1, 2]", "is a JSON list, expected an object")])
def test_bad_metadata_names_the_file_and_field(tmp_path, text, problem):
    path = tmp_path / "meta.npz"
    np.savez(path, __kind__=np.array("Thing"), __format_version__=np.array(1),
             __metadata__=np.array(text))
    with pytest.raises(FileFormatError, match=rf"meta\.npz: field '__metadata__' {problem}"):
        load_archive(path, "Thing")


def test_a_missing_file_raises_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_archive(tmp_path / "absent.npz", "Thing")


def test_save_wants_the_npz_suffix(tmp_path):
    with pytest.raises(FileFormatError, match=r"out\.npy: expected a file name ending in \.npz"):
        save_archive(tmp_path / "out.npy", "Thing", {})
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_leaves_nothing_behind(tmp_path):
    target = atomic_write_bytes(tmp_path / "out.bin", b"old contents")
    with pytest.raises(TypeError):
        atomic_write_bytes(target, "text, not bytes")
    assert list(tmp_path.iterdir()) == [target]  # no temporary file left
    assert target.read_bytes() == b"old contents"  # and the old file untouched
    with pytest.raises(TypeError, match="cannot store object"):
        save_archive(tmp_path / "meta.npz", "Thing", {}, {"bad": object()})
    assert list(tmp_path.iterdir()) == [target]


def test_outputs_get_the_mode_plain_open_gives(tmp_path):
    path = atomic_write_bytes(tmp_path / "out.bin", b"data")
    reference = tmp_path / "plain.bin"
    reference.write_bytes(b"data")
    mode = stat.S_IMODE(path.stat().st_mode)
    assert mode != 0o600  # mkstemp's mode must not leak into outputs
    assert mode == stat.S_IMODE(reference.stat().st_mode)


def test_software_versions_name_the_packages_that_shape_results():
    versions = software_versions()
    assert {"hoap2-eigenpose", "python", *RESULT_PACKAGES} <= set(versions)
    assert {"numpy", "scipy", "mujoco", "placo", "pin", "casadi", "ezc3d"} <= set(RESULT_PACKAGES)
    assert versions["numpy"] == np.__version__
    assert versions["python"] == platform.python_version()
    json.dumps(versions)
    versions["numpy"] = "changed"
    assert software_versions()["numpy"] == np.__version__  # each call gets its own copy


def test_versions_read_from_the_headers_match_importlib_metadata(tmp_path):
    for distribution in importlib_metadata.distributions():
        assert _metadata_version(distribution) == distribution.version
    (tmp_path / "METADATA").write_text("Metadata-Version: 2.1\nName: thing\nversion: 1.2.3\n\n"
                                       "Version: 9.9 (the README, not a header)\n")
    distribution = importlib_metadata.PathDistribution(tmp_path)
    assert _metadata_version(distribution) == distribution.version == "1.2.3"


def test_software_versions_name_the_commit_of_this_checkout():
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        pytest.skip("not run from a git checkout")
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                          text=True, check=True).stdout.strip()
    assert head.startswith(software_versions()["git_commit"].removesuffix("-dirty"))


def test_git_commit_is_marked_dirty_when_tracked_files_change(tmp_path):
    assert _git_commit(tmp_path) is None  # not a checkout
    def git(*args):
        subprocess.run(["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t",
                        *args], check=True, capture_output=True)
    git("init", "-q")
    (tmp_path / "module.py").write_text("x = 1\n")
    git("add", "module.py")
    git("commit", "-q", "-m", "one")
    commit = _git_commit(tmp_path)
    assert len(commit) == 12 and int(commit, 16) >= 0
    (tmp_path / "untracked.txt").write_text("not part of the code")
    assert _git_commit(tmp_path) == commit
    (tmp_path / "module.py").write_text("x = 2\n")
    assert _git_commit(tmp_path) == commit + "-dirty"


def test_the_versions_line_names_the_project_commit_and_every_package():
    versions = {"hoap2-eigenpose": "0.1.0", "git_commit": "0123456789ab", "python": "3.11.7",
                "numpy": "2.3.5", "mujoco": "4.1.0"}
    assert software_versions_line(versions) == (
        "versions: hoap2-eigenpose 0.1.0 (git 0123456789ab), python 3.11.7, numpy 2.3.5, "
        "mujoco 4.1.0")
    assert software_versions_line({"numpy": "2.3.5"}) == "versions: hoap2-eigenpose ?, numpy 2.3.5"
    line = software_versions_line()
    assert line.startswith("versions: hoap2-eigenpose ") and "\n" not in line
    for dist in RESULT_PACKAGES:
        assert f" {dist} {software_versions()[dist]}" in line
