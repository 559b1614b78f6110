"""The documentation's code runs: docs/api.md's example, block after block, in one session."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parents[2] / "docs"


def python_blocks(page: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", page.read_text(encoding="utf-8"), re.M | re.S)


def test_the_api_page_runs(tmp_path: Path) -> None:
    blocks = python_blocks(DOCS / "api.md")
    assert len(blocks) >= 4  # loading and running, stepping, fusing, a controller of one's own
    script = tmp_path / "api_example.py"
    script.write_text("\n\n".join(blocks), encoding="utf-8")
    # From a folder outside the checkout: the bundled worlds are found by name.
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    out = done.stdout.splitlines()
    assert out[0].startswith("goal ")
    assert any(line.startswith("dsmh [") for line in out)
    assert "goal" in out  # the controller written on the page reaches the goal of its room
    assert out[-1].startswith("with the mean rule: ") and out[-1].endswith(" mean")
