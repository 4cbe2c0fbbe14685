"""Shared paths for the retarget tests: the real recordings in ../shared/data/mocap."""

from pathlib import Path

import pytest

MOCAP = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "mocap"
RECORDINGS = sorted(p.name for p in MOCAP.glob("*") if p.suffix in (".c3d", ".trc", ".bvh"))


@pytest.fixture(scope="session")
def mocap() -> Path:
    return MOCAP
