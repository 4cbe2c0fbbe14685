"""The packages' layering, pyproject.toml's import-linter contract: imports point down only."""

import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_the_contract_covers_every_package_of_the_distribution():
    packaged = {name.rstrip("*") for name in PYPROJECT["tool"]["setuptools"]["packages"]["find"]
                ["include"]}
    linted = set(PYPROJECT["tool"]["importlinter"]["root_packages"])
    layered = {name.strip() for layer in PYPROJECT["tool"]["importlinter"]["contracts"][0]
               ["layers"] for name in layer.split("|")}
    assert packaged == linted == layered


def test_imports_point_down_the_layers():
    lint_imports = Path(sys.executable).with_name("lint-imports")
    result = subprocess.run([str(lint_imports), "--no-cache", "--no-logo"], cwd=ROOT,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
