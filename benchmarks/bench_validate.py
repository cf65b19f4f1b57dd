"""animtool validate vs the Khronos glTF-Validator: files per second on the shared assets.

Run: ``python benchmarks/bench_validate.py [--repeat 5]``

animtool is measured in-process (``animtool.validate.validate_file`` over every asset, repeated)
and as one CLI run over the whole folder; Khronos through ``tests/khronos_validate.cjs`` (one
node process per file, as CI runs it) when Node and the npm package are present.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

from _common import machine_line

from animtool.validate import validate_file

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "assets" / "gltf"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    files = sorted(SHARED.rglob("*.gl*"))
    if not files:
        sys.exit(f"no assets under {SHARED}")
    print(f"{machine_line()}; {len(files)} files")
    t0 = time.perf_counter()
    for _ in range(args.repeat):
        for f in files:
            validate_file(f)
    dt = time.perf_counter() - t0
    print(f"animtool in-process   {len(files) * args.repeat / dt:7.1f} files/s")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "animtool.cli.main", "validate", str(SHARED),
                    "--format", "json"], capture_output=True, check=False)
    print(f"animtool CLI, 1 run   {len(files) / (time.perf_counter() - t0):7.1f} files/s")
    sys.path.insert(0, str(ROOT / "tests"))
    import khronos

    ok, why = khronos.validator_available()
    if not ok:
        print(f"Khronos validator: skipped ({why})")
        return
    t0 = time.perf_counter()
    for f in files:
        khronos.validate(f)
    print(f"Khronos, node per file {len(files) / (time.perf_counter() - t0):7.1f} files/s")


if __name__ == "__main__":
    main()
