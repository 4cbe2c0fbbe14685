#!/usr/bin/env bash
# Set up everything the toolkit needs on a fresh machine: a virtual environment in .venv with the
# project installed (editable, with test and benchmark extras) and, where we are root on Debian,
# the headless Chromium that the viewer's browser test drives.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[test,bench]"

if ! command -v chromium >/dev/null 2>&1 || ! command -v chromedriver >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null
    else
        echo "note: chromium/chromedriver not found and not root: the browser test will be skipped" >&2
    fi
fi
echo "installed into $(pwd)/.venv"
