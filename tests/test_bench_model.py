"""bench/model.py's paper-preset path (bf16, paper widths) runs on CPU at reduced depth."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "bench" / "model.py"


def test_paper_preset_bench_runs_on_cpu_at_reduced_depth():
    result = subprocess.run([sys.executable, str(BENCH), "--only", "paper", "--repeats", "2",
                             "--paper-depth", "1"], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    row = next(line for line in result.stdout.splitlines() if line.startswith("| paper "))
    assert "1562" in row and "depth 1 per stack" in row
