"""hoap2_description.lazy: package names resolved on first use, on the real packages."""

from __future__ import annotations

import subprocess
import sys

import pytest

import hoap2_description
from hoap2_description.lazy import lazy_attributes


def test_exports_resolve_to_their_modules_objects():
    from hoap2_description.joints import JOINT_NAMES

    assert hoap2_description.JOINT_NAMES is JOINT_NAMES
    assert "home_pose" in dir(hoap2_description)


def test_submodules_are_attributes_and_unknown_names_raise():
    getattr_, _ = lazy_attributes("hoap2_description", {}, {})
    assert getattr_("fileio").__name__ == "hoap2_description.fileio"
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        getattr_("no_such_name")


def test_importing_the_packages_loads_no_submodule_yet():
    script = ("import sys, hoap2_description, retarget\n"
              "print(' '.join(m for m in sys.modules if m.startswith(('hoap2_description.', "
              "'retarget.'))))")
    loaded = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            check=True).stdout.split()
    assert loaded == ["hoap2_description.lazy"]
