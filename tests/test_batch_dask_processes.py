"""``animtool batch --scheduler`` on a real Dask cluster: a LocalCluster of two worker
processes (not threads in this process), driven through the command line as a user would.

Same bytes as ``--jobs 1``, the corrupt file reported in the JUnit report with exit 1, and
Ctrl-C: exit 130, only whole outputs, ``--skip-existing`` resumes (issue 22).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import animtool

distributed = pytest.importorskip(
    "distributed", reason="dask.distributed not installed (pip install 'animtool[dask]')")

REPO = Path(__file__).resolve().parents[1]
HUMANOID = REPO / "sample_assets" / "humanoid.glb"
PIPELINE = '[[pass]]\nname = "compress"\n'


def _cli(*args: str | Path) -> list[str]:
    return [sys.executable, "-m", "animtool.cli.main", *map(str, args)]


def _digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as c:
        yield c


@pytest.fixture
def library(tmp_path: Path) -> tuple[Path, Path]:
    lib = tmp_path / "lib"
    (lib / "deep").mkdir(parents=True)
    for i in range(3):
        shutil.copy(HUMANOID, lib / f"h{i}.glb")
    shutil.copy(HUMANOID, lib / "deep" / "h.glb")
    (lib / "deep" / "corrupt.glb").write_bytes(HUMANOID.read_bytes()[:3000])
    toml = tmp_path / "pipeline.toml"
    toml.write_text(PIPELINE)
    return lib, toml


def test_two_worker_processes_write_the_bytes_of_jobs_1(cluster, library, tmp_path: Path
                                                        ) -> None:
    lib, toml = library
    with distributed.Client(cluster) as client:
        pids = set(client.run(os.getpid).values())
    assert len(pids) == 2 and os.getpid() not in pids  # two real worker processes
    serial, remote = tmp_path / "serial", tmp_path / "remote"
    one = subprocess.run(_cli("batch", toml, lib, "--out-dir", serial, "--jobs", "1"),
                         capture_output=True, text=True, timeout=300)
    junit = tmp_path / "report.xml"
    two = subprocess.run(_cli("batch", toml, lib, "--out-dir", remote, "--scheduler",
                              cluster.scheduler_address, "--format", "junit", "--report", junit),
                         capture_output=True, text=True, timeout=300)
    assert one.returncode == 1 and two.returncode == 1, two.stderr  # the corrupt file
    assert _digest(remote) == _digest(serial) and len(_digest(remote)) == 4
    cases = ET.parse(junit).getroot().iter("testcase")
    failed = [c.get("name") for c in cases if c.find("failure") is not None
              or c.find("error") is not None]
    assert failed and all("corrupt.glb" in name for name in failed), failed


def test_ctrl_c_on_a_cluster_run_leaves_whole_outputs_and_resumes(cluster, tmp_path: Path
                                                                  ) -> None:
    lib, out = tmp_path / "lib", tmp_path / "out"
    lib.mkdir()
    count = 6
    for i in range(count):
        shutil.copy(HUMANOID, lib / f"h{i}.glb")
    toml = tmp_path / "pipeline.toml"
    toml.write_text(PIPELINE)
    proc = subprocess.Popen(_cli("batch", toml, lib, "--out-dir", out, "--scheduler",
                                 cluster.scheduler_address),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (out.is_dir() and list(out.glob("h*.glb"))):
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    done = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    if proc.returncode == 0:  # the run finished before the signal arrived
        assert len(done) == count
    else:
        assert proc.returncode == 130, err
        assert "--skip-existing" in err
    assert all(not name.startswith(".") for name in done), done  # no temporary files
    for name in done:
        assert len(animtool.load(out / name).clips) == 4  # every output there is whole
    again = subprocess.run(_cli("batch", toml, lib, "--out-dir", out, "--scheduler",
                                cluster.scheduler_address, "--skip-existing"),
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(f"h{i}.glb" for i in range(count))
