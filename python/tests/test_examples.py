"""examples/python/quickstart.py runs headless and writes its figure."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_the_quickstart_runs_headless_and_writes_its_figure(tmp_path):
    pytest.importorskip("matplotlib")
    output = tmp_path / "quickstart.png"
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "python" / "quickstart.py"), str(output)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "a2 = 9.99" in done.stdout
    assert output.stat().st_size > 10_000
