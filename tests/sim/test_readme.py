"""The Python examples of sim/README.md and hw/README.md run as written (hw's drives sim)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _python_blocks(readme):
    return re.findall(r"```python\n(.*?)```", (ROOT / readme).read_text(), re.S)


@pytest.mark.parametrize("readme", ["sim/README.md", "hw/README.md"])
def test_every_python_block_runs(readme, tmp_path):
    blocks = _python_blocks(readme)
    assert blocks
    for code in blocks:
        result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                                text=True, timeout=120)
        assert result.returncode == 0, f"{readme}:\n{code}\n{result.stderr}"
