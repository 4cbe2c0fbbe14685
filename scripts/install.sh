#!/usr/bin/env bash
# Set up everything the toolkit needs on a fresh machine: a virtual environment in .venv with the
# exact versions of requirements.lock (so that figures repeat as measured), the project itself
# (editable, no further dependencies) and, where we are root on Debian, the headless Chromium that
# the viewer's browser test drives.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
# The lock first, then the project on top of it: --no-deps keeps pip from resolving anything
# anew, and `pip check` fails the install if the lock no longer satisfies pyproject.toml.
.venv/bin/python -m pip install --quiet -r requirements.lock
.venv/bin/python -m pip install --quiet --no-deps -e .
.venv/bin/python -m pip check

if ! command -v chromium >/dev/null 2>&1 || ! command -v chromedriver >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null
    else
        echo "note: chromium/chromedriver not found and not root: the browser test will be skipped" >&2
    fi
fi
echo "installed into $(pwd)/.venv from requirements.lock"
