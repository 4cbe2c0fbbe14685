"""Shared paths for the retarget tests: the real recordings in ../shared/data/mocap."""

from pathlib import Path

import pytest

MOCAP = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "mocap"
RECORDINGS = sorted(p.name for p in MOCAP.glob("*") if p.suffix in (".c3d", ".trc", ".bvh"))


@pytest.fixture(scope="session")
def mocap() -> Path:
    return MOCAP


def _edited_vicon(path: Path, edit) -> Path:
    """The Vicon walk with its parameters changed by ``edit(parameters)``, written to ``path``."""
    import ezc3d

    c3d = ezc3d.c3d(str(MOCAP / "vicon_pig_fullbody_walk.c3d"))
    edit(c3d["parameters"])
    c3d.write(str(path))
    return path


VICON_UPPER_BODY = {"LFHD", "RFHD", "LBHD", "RBHD", "C7", "CLAV", "T10", "STRN", "PELO", "LSHO",
                    "RSHO", "LELB", "RELB", "LWRA", "LWRB", "RWRA", "RWRB", "LHUO", "RHUO",
                    "LRAO", "RRAO", "LHUP", "RHUP"}
"""The Vicon walk's labels of the head, torso, pelvis origin and arms (of ``vicon_pig``)."""


@pytest.fixture(scope="session")
def upside_down_c3d(tmp_path_factory) -> Path:
    """The Vicon walk declaring -Z as its up axis (POINT:Y_SCREEN): read upside down."""
    def flip(parameters):
        parameters["POINT"]["Y_SCREEN"]["value"] = ["-Z"]
    return _edited_vicon(tmp_path_factory.mktemp("quirks") / "upside_down.c3d", flip)


@pytest.fixture(scope="session")
def legless_c3d(tmp_path_factory) -> Path:
    """The Vicon walk with every label but the upper body's renamed (X<index>): no leg marker."""
    def rename(parameters):
        labels = parameters["POINT"]["LABELS"]["value"]
        parameters["POINT"]["LABELS"]["value"] = [
            label if label in VICON_UPPER_BODY else f"X{i}" for i, label in enumerate(labels)]
    return _edited_vicon(tmp_path_factory.mktemp("quirks") / "legless.c3d", rename)
