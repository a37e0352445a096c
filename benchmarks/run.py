"""Run every benchmark in this folder (bench_*.py), one after another, and print their reports.

    python benchmarks/run.py [--quick]

Each report is Markdown with the machine it ran on; copy the latest into benchmarks/RESULTS.md.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    extra = sys.argv[1:]
    status = 0
    for script in sorted(HERE.glob("bench_*.py")):
        print(f"<!-- {script.name} -->", flush=True)
        res = subprocess.run([sys.executable, str(script), *extra])
        status = status or res.returncode
        print(flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
