"""Start-up time of the CLI: ``animtool --help`` against ``python -c pass`` (issue 21 item 1).

Each is run as a fresh process (``sys.executable``, this checkout on ``PYTHONPATH``), 10 times;
the median wall time of each, and ``--help`` of one pass command (which imports its pass, so
numpy), are written to ``benchmarks/results/bench_startup.txt`` with the commit. The target is
``animtool --help`` under 0.25 s; ``python -c pass`` is the floor no CLI can beat.

Run: ``python benchmarks/bench_startup.py``
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from _common import machine_line, median_time

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "bench_startup.txt"
REPEAT = 10
TARGET = 0.25  # s
# what the ``animtool`` console script runs (pyproject's [project.scripts])
ANIMTOOL = ["-c", "import sys; from animtool.cli.main import main; main(sys.argv[1:])"]


def _timed(args: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=str(ROOT))

    def once() -> None:
        subprocess.run([sys.executable, *args], check=True, env=env, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)

    once()  # warm the file cache and the .pyc files
    return median_time(once, REPEAT)


def main() -> None:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, text=True,
                            capture_output=True).stdout.strip() or "unknown"
    floor = _timed(["-c", "pass"])
    click_only = _timed(["-c", "import click.core"])
    top = _timed([*ANIMTOOL, "--help"])
    command = _timed([*ANIMTOOL, "compress", "--help"])
    lines = [
        machine_line(),
        f"commit: {commit}",
        f"median of {REPEAT} fresh processes, wall seconds",
        f"python -c pass              {floor:.3f}",
        f"python -c 'import click'    {click_only:.3f}  (the CLI framework alone)",
        f"animtool --help             {top:.3f}  ({top - floor:+.3f} over the floor; target "
        f"< {TARGET:g}: {'met' if top < TARGET else 'NOT met'})",
        f"animtool compress --help    {command:.3f}  (imports the pass and numpy)",
    ]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
