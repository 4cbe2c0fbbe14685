"""Figures that reproduce: ``requirements.lock`` pins what pyproject.toml declares, the
environment runs what the lock pins, and every benchmark names the versions it ran with."""

from __future__ import annotations

import re
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from hoap2_description.fileio import RESULT_PACKAGES

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"
EXTRAS = ("test", "bench")
"""The extras scripts/install.sh installs, so the ones the lock must cover."""


def _declared() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    optional = project["optional-dependencies"]
    return [Requirement(line) for line in
            [*project["dependencies"], *(line for extra in EXTRAS for line in optional[extra])]]


def _locked() -> dict[str, str]:
    """Canonical distribution name -> the version the lock pins (every line must be ``==``)."""
    pins = {}
    for number, line in enumerate(LOCK.read_text().splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        requirement = Requirement(line)
        (specifier,) = requirement.specifier  # exactly one specifier per line
        assert specifier.operator == "==", f"{LOCK.name}:{number}: {line!r} is not an exact pin"
        pins[canonicalize_name(requirement.name)] = specifier.version
    return pins


def test_every_declared_dependency_is_pinned_to_a_version_it_allows():
    pins = _locked()
    for requirement in _declared():
        name = canonicalize_name(requirement.name)
        assert name in pins, (f"{requirement} (pyproject.toml) is not in {LOCK.name}; "
                              "regenerate the lock (README.md, 'Installing')")
        assert requirement.specifier.contains(pins[name], prereleases=True), (
            f"{LOCK.name} pins {name}=={pins[name]}, outside pyproject.toml's {requirement}")


def test_placo_and_pin_are_locked_at_the_pair_placo_is_built_against():
    pins = _locked()
    declared = {canonicalize_name(r.name): r for r in _declared()}
    assert pins["placo"] == "0.10.2" and pins["pin"] == "3.8.0"
    assert str(declared["placo"].specifier) == f"=={pins['placo']}"
    assert str(declared["pin"].specifier) == f"=={pins['pin']}"
    placo_needs = [Requirement(line) for line in metadata.requires("placo")]
    (needs_pin,) = [r for r in placo_needs if r.name == "pin" and r.marker is None]
    assert needs_pin.specifier.contains(pins["pin"])


def test_the_result_shaping_packages_run_at_their_locked_versions():
    """What CI checks after installing from the lock; elsewhere, a hint to run the install."""
    pins = _locked()
    running = {dist: metadata.version(dist) for dist in RESULT_PACKAGES}
    assert running == {dist: pins[dist] for dist in RESULT_PACKAGES}, (
        f"this environment differs from {LOCK.name}; run `bash scripts/install.sh`")


def test_the_lock_is_closed_under_the_requirements_of_what_it_pins():
    """Every locked distribution that is installed at its pin needs only what the lock pins."""
    pins = _locked()
    for name, version in pins.items():
        try:
            if metadata.version(name) != version:
                continue
        except metadata.PackageNotFoundError:
            continue
        for line in metadata.requires(name) or []:
            needed = Requirement(line)
            if needed.marker is not None and not needed.marker.evaluate({"extra": ""}):
                continue
            needed_name = canonicalize_name(needed.name)
            assert needed_name in pins, f"{name} {version} needs {needed}, not in {LOCK.name}"
            assert needed.specifier.contains(pins[needed_name], prereleases=True), (
                f"{name} {version} needs {needed}; {LOCK.name} pins {pins[needed_name]}")


@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "bench").glob("[!_]*.py")))
def test_every_benchmark_prints_the_versions_right_after_parsing_its_arguments(script):
    text = (ROOT / "bench" / script).read_text()
    assert re.search(r"^( +)args = parser\.parse_args\(.*\)\n\1print\(software_versions_line\(\), "
                     r"flush=True\)$", text, re.M), script
