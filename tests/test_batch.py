"""Batch runs: isolation of failures, layout, skip-existing, pool and Dask, progress, reports."""

from __future__ import annotations

import hashlib
import io
import json
import os
import posixpath
import shutil
import signal
import subprocess
import sys
import time
import uuid
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import animtool
from animtool import batch
from animtool import pipeline as pl
from animtool.errors import UsageError
from animtool.validate import ERROR, validate_file

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "sample_assets"
SHARED_GLTF = REPO.parent / "shared" / "assets" / "gltf"
# small and quick shared assets (the big ones are in the benchmark)
SHARED_PICK = ("Fox.glb", "greenman.glb", "AnimatedMorphCube.glb", "SimpleSkin.gltf",
               "SimpleMorph.gltf", "rigged_simple.gltf")
COMPRESS = pl.from_passes(["compress"])


def _digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def make_library(root: Path) -> list[str]:
    """About ten inputs in nested folders, one of them corrupt; returns their relative paths."""
    (root / "walk" / "deep").mkdir(parents=True)
    (root / "broken").mkdir()
    shutil.copy(SAMPLES / "humanoid.glb", root / "humanoid.glb")
    shutil.copy(SAMPLES / "humanoid.glb", root / "walk" / "humanoid_a.glb")
    shutil.copy(SAMPLES / "humanoid.gltf", root / "walk" / "deep" / "humanoid.gltf")
    shutil.copy(SAMPLES / "humanoid.bin", root / "walk" / "deep" / "humanoid.bin")
    (root / "broken" / "corrupt.glb").write_bytes((SAMPLES / "humanoid.glb").read_bytes()[:3000])
    shared = [n for n in SHARED_PICK if (SHARED_GLTF / n).is_file()]
    if shared:
        (root / "shared").mkdir()
        for name in shared:
            shutil.copy(SHARED_GLTF / name, root / "shared" / name)
    else:  # still about ten files
        for i in range(len(SHARED_PICK)):
            shutil.copy(SAMPLES / "humanoid.glb", root / "walk" / f"copy_{i}.glb")
    (root / "notes.txt").write_text("not an asset\n")
    return sorted(str(p.relative_to(root)) for p in root.rglob("*")
                  if p.suffix in (".glb", ".gltf"))


@pytest.fixture(scope="module")
def pooled(tmp_path_factory: pytest.TempPathFactory):
    """One batch over the library with a pool of two workers (shared by the tests below)."""
    root = tmp_path_factory.mktemp("batch")
    lib, out = root / "lib", root / "out"
    lib.mkdir()
    names = make_library(lib)
    before = _digest(lib)
    stream = io.StringIO()
    progress = batch.Progress(len(names), stream=stream, tty=False)
    report = batch.run_batch(COMPRESS, [lib], out, jobs=2, progress=progress)
    return {"lib": lib, "out": out, "names": names, "report": report, "before": before,
            "progress": stream.getvalue()}


def test_the_corrupt_file_is_reported_and_every_other_file_is_written(pooled) -> None:
    report, out = pooled["report"], pooled["out"]
    assert len(report.files) == len(pooled["names"]) >= 10
    failed = report.failed
    assert [f.input for f in failed] == [str(pooled["lib"] / "broken" / "corrupt.glb")]
    err = failed[0].error
    assert err["stage"] == "load" and err["pass"] is None
    assert "truncated GLB" in err["message"]
    assert not (out / "broken" / "corrupt.glb").exists()
    ok = [f for f in report.files if f.status == batch.OK]
    assert len(ok) == len(report.files) - 1
    for f in ok:
        written = animtool.load(f.output)
        source = animtool.load(f.input)
        assert [c.name for c in written.clips] == [c.name for c in source.clips]
        assert not [i for i in validate_file(f.output) if i.severity <= ERROR], f.output
        assert f.bytes_out == sum(p.stat().st_size for p in pl.output_files(Path(f.output)))
        (summary,) = [p["summary"] for p in f.passes]
        assert summary["max_error"] <= summary["bound"]
        assert summary["bytes_after"] <= summary["bytes_before"]
    # a process pool did the work
    assert report.jobs == 2
    assert all(f.worker != f"pid {os.getpid()}" for f in ok)


def test_the_relative_layout_is_kept_and_inputs_are_untouched(pooled) -> None:
    out, lib = pooled["out"], pooled["lib"]
    expected = {n for n in pooled["names"] if n != "broken/corrupt.glb"}
    written = {str(p.relative_to(out)) for p in out.rglob("*") if p.suffix in (".glb", ".gltf")}
    assert written == expected
    assert (out / "walk" / "deep" / "humanoid.bin").is_file()  # .gltf with its buffer
    assert not list(out.rglob(".*"))  # no temporary files left behind
    assert _digest(lib) == pooled["before"]


def test_json_report_lists_every_file_with_sizes_and_pass_figures(pooled) -> None:
    doc = json.loads(batch.json_report(pooled["report"]))
    assert doc["summary"]["files"] == len(pooled["names"])
    assert doc["summary"]["failed"] == 1 and doc["summary"]["ok"] == len(pooled["names"]) - 1
    assert doc["pipeline"] == {"pass": [{"name": "compress"}]}
    by_name = {Path(f["input"]).name: f for f in doc["files"]}
    human = by_name["humanoid.glb"]
    assert human["status"] == "ok" and human["seconds"] > 0
    assert human["bytes_in"] == (SAMPLES / "humanoid.glb").stat().st_size
    assert 0 < human["bytes_out"] < human["bytes_in"]
    (p,) = human["passes"]
    assert p["pass"] == "compress" and p["index"] == 0
    assert {"bytes_before", "bytes_after", "max_error", "bound"} <= set(p["summary"])
    bad = by_name["corrupt.glb"]
    assert bad["status"] == "failed" and bad["bytes_out"] is None
    assert bad["error"]["stage"] == "load"


def test_junit_report_parses_with_a_failure_for_the_corrupt_file(pooled) -> None:
    root = ET.fromstring(batch.junit_report(pooled["report"]))
    suite = root.find("testsuite")
    cases = suite.findall("testcase")
    assert suite.get("tests") == str(len(cases)) == str(len(pooled["names"]))
    assert suite.get("failures") == "1"
    failing = [c for c in cases if c.find("failure") is not None]
    assert len(failing) == 1 and failing[0].get("name").endswith("corrupt.glb")
    failure = failing[0].find("failure")
    assert failure.get("type") == "load" and "truncated GLB" in failure.get("message")
    ok = [c for c in cases if c.find("failure") is None]
    assert all("compress: bytes" in c.find("system-out").text for c in ok)


def test_text_report_and_summary_line(pooled) -> None:
    text = batch.text_report(pooled["report"])
    lines = text.splitlines()
    assert lines[-1].startswith(f"batch: FAILED: {len(pooled['names'])} files: "
                                f"{len(pooled['names']) - 1} ok, 1 failed, 0 skipped in ")
    assert any(line.startswith("FAILED") and "corrupt.glb: load: " in line for line in lines)
    assert sum(line.startswith("ok ") for line in lines) == len(pooled["names"]) - 1


def test_progress_lines_when_not_a_terminal(pooled) -> None:
    lines = pooled["progress"].splitlines()
    n = len(pooled["names"])
    assert lines[0] == f"batch: {n} files, 1 pass (compress), 2 jobs"
    assert lines[1].startswith(f"batch: 0/{n} files, ")
    assert any(line.startswith("batch: FAILED ") and "corrupt.glb: load:" in line
               for line in lines)
    assert lines[-1].startswith(f"batch: {n}/{n} files, 1 failed, ")
    assert "files/s" in lines[-1] and "ETA" in lines[-1]
    assert "\r" not in pooled["progress"] and "\x1b" not in pooled["progress"]


def test_progress_bar_on_a_terminal() -> None:
    now = [0.0]
    stream = io.StringIO()
    progress = batch.Progress(4, stream=stream, tty=True, clock=lambda: now[0], columns=200)
    progress.start("4 files")
    for i, status in enumerate(["ok", "failed", "ok", "ok"]):
        now[0] += 2.0
        progress.advance(batch.FileResult(i, f"f{i}.glb", f"o{i}.glb", status,
                                          error={"stage": "load", "pass": None, "index": None,
                                                 "message": "bad"} if status == "failed"
                                          else None))
    progress.close()
    text = stream.getvalue()
    assert "\r[##############..............]  50% 2/4 files, 1 failed, 0.50 files/s, ETA 0:04"\
        in text
    assert "\r\x1b[Kbatch: FAILED f1.glb: load: bad\n" in text  # above the bar
    assert text.endswith("[############################] 100% 4/4 files, 1 failed, 0.50 files/s, "
                         "ETA 0:00, 0:08 elapsed\x1b[K\n")
    narrow = batch.Progress(4, stream=io.StringIO(), tty=True, columns=40)
    narrow.show(force=True)
    drawn = narrow.stream.getvalue()
    assert drawn.startswith("\r[....") and drawn.endswith("\x1b[K") and len(drawn) == 1 + 39 + 3


def test_plain_progress_lines_are_periodic() -> None:
    now = [0.0]
    stream = io.StringIO()
    progress = batch.Progress(100, stream=stream, tty=False, interval=10.0, clock=lambda: now[0])
    progress.start("100 files")
    for i in range(100):
        now[0] += 1.0
        progress.advance(batch.FileResult(i, "a", "b", "ok"))
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2 + 10  # start, 0/100, every 10 s, and the last
    assert lines[-1] == "batch: 100/100 files, 1.00 files/s, ETA 0:00, 1:40 elapsed"


def test_skip_existing_resumes(pooled, tmp_path: Path) -> None:
    out = tmp_path / "out"
    shutil.copytree(pooled["out"], out)
    (out / "humanoid.glb").unlink()
    report = batch.run_batch(COMPRESS, [pooled["lib"]], out, jobs=1, skip_existing=True,
                             quiet=True)
    status = {Path(f.input).name: f.status for f in report.files}
    assert status.pop("humanoid.glb") == "ok" and status.pop("corrupt.glb") == "failed"
    assert set(status.values()) == {"skipped"}
    again = (out / "humanoid.glb").read_bytes()
    assert again == (pooled["out"] / "humanoid.glb").read_bytes()  # deterministic
    assert report.summary()["skipped"] == len(report.files) - 2


def test_globs_files_and_collisions(tmp_path: Path) -> None:
    lib = tmp_path / "lib"
    (lib / "a" / "b").mkdir(parents=True)
    for p in ("a/one.glb", "a/b/two.glb", "three.glb"):
        shutil.copy(SAMPLES / "humanoid.glb", lib / p)
    out = tmp_path / "out"
    jobs = batch.plan([str(lib / "a" / "**" / "*.glb"), lib / "three.glb"], out)
    assert [(Path(j.input).name, Path(j.output).relative_to(out).as_posix()) for j in jobs] == [
        ("two.glb", "b/two.glb"), ("one.glb", "one.glb"), ("three.glb", "three.glb")]
    # the same file twice is one job
    assert len(batch.plan([lib / "three.glb", str(lib / "three.glb")], out)) == 1
    # a .bvh and a .glb with one stem would write one output
    (lib / "three.bvh").write_text("HIERARCHY\n")
    with pytest.raises(UsageError, match="two inputs would write the same output"):
        batch.plan([lib], out)
    (lib / "three.bvh").unlink()
    # writing into the inputs' own folder would overwrite them
    with pytest.raises(UsageError, match="refusing to overwrite the input"):
        batch.plan([lib], lib)
    # an --out-dir inside the inputs is never read as input
    inner = lib / "out"
    inner.mkdir()
    shutil.copy(SAMPLES / "humanoid.glb", inner / "old.glb")
    assert all("old.glb" not in j.input for j in batch.plan([lib], inner))
    with pytest.raises(UsageError, match="no such file or directory"):
        batch.plan([tmp_path / "missing"], out)
    with pytest.raises(UsageError, match="no files match"):
        batch.plan([str(tmp_path / "*.nope")], out)


def test_dask_local_cluster_gives_the_same_bytes_as_the_pool(pooled, tmp_path: Path) -> None:
    distributed = pytest.importorskip(
        "distributed", reason="dask.distributed not installed (pip install 'animtool[dask]')")
    out = tmp_path / "dask"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        report = batch.run_batch(COMPRESS, [pooled["lib"]], out,
                                 scheduler=cluster.scheduler_address, quiet=True)
    assert report.scheduler == cluster.scheduler_address and report.jobs is None
    assert [f.status for f in report.files] == [f.status for f in pooled["report"].files]
    got, want = _digest(out), _digest(pooled["out"])
    assert got == want and len(got) >= 9


def test_ctrl_c_leaves_no_partial_output_and_skip_existing_resumes(tmp_path: Path) -> None:
    lib, out = tmp_path / "lib", tmp_path / "out"
    lib.mkdir()
    count = 8
    for i in range(count):
        shutil.copy(SAMPLES / "humanoid.glb", lib / f"h{i}.glb")
    toml = tmp_path / "p.toml"
    toml.write_text('[[pass]]\nname = "compress"\n')
    script = ("import sys\nfrom animtool.cli.main import main\n"
              "if __name__ == '__main__':\n    main(sys.argv[1:])\n")
    (tmp_path / "entry.py").write_text(script)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, str(tmp_path / "entry.py"), "batch", str(toml),
                             str(lib), "--out-dir", str(out), "--jobs", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (out.is_dir() and
                                                   list(out.glob("h*.glb"))):
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C on a terminal does: the whole group
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "animtool: error: batch interrupted: " in err and "--skip-existing" in err
    done = sorted(p.name for p in out.iterdir())
    assert all(not name.startswith(".") for name in done), done  # no temporary files
    assert 1 <= len(done) < count, done
    for name in done:  # every output there is whole
        assert len(animtool.load(out / name).clips) == 4
    report = batch.run_batch(COMPRESS, [lib], out, jobs=1, skip_existing=True, quiet=True)
    assert report.count("skipped") == len(done)
    assert report.count("ok") == count - len(done)
    assert sorted(p.name for p in out.iterdir()) == [f"h{i}.glb" for i in range(count)]


# ---------------------------------------------------------------------------- fsspec URLs
# a part of the pooled library: a GLB, a .gltf with its .bin in a subfolder, a corrupt GLB
URL_NAMES = ("humanoid.glb", "walk/deep/humanoid.gltf", "walk/deep/humanoid.bin",
             "broken/corrupt.glb")


@pytest.fixture
def memory_fs():
    """fsspec's in-process ``memory://`` filesystem and a fresh root folder on it."""
    fsspec = pytest.importorskip("fsspec", reason="fsspec not installed (animtool[dask])")
    fs = fsspec.filesystem("memory")
    root = f"/animtool-{uuid.uuid4().hex[:8]}"
    yield fs, root
    if fs.exists(root):
        fs.rm(root, recursive=True)


def _memory_digest(fs, root: str) -> dict[str, bytes]:
    return {posixpath.relpath(p, root): fs.cat_file(p) for p in fs.find(root)}


def test_memory_urls_give_the_local_bytes_and_skip_existing(pooled, memory_fs) -> None:
    fs, root = memory_fs
    fs.pipe({f"{root}/lib/{n}": (pooled["lib"] / n).read_bytes() for n in URL_NAMES})
    lib, out = f"memory://{root}/lib", f"memory://{root}/out"
    report = batch.run_batch(COMPRESS, [lib], out, jobs=1, quiet=True)
    # the local layout and order (a folder's files before its subfolders)
    assert [f.input for f in report.files] == [f"memory://{root}/lib/{n}" for n in (
        "humanoid.glb", "broken/corrupt.glb", "walk/deep/humanoid.gltf")]
    assert report.files[0].output == f"memory://{root}/out/humanoid.glb"
    (bad,) = report.failed
    assert bad.input.endswith("/broken/corrupt.glb") and bad.error["stage"] == "load"
    assert "truncated GLB" in bad.error["message"] and "\n" not in bad.error["message"]
    written = _memory_digest(fs, f"{root}/out")
    assert set(written) == {"humanoid.glb", "walk/deep/humanoid.gltf", "walk/deep/humanoid.bin"}
    assert written == {n: (pooled["out"] / n).read_bytes() for n in written}  # the local bytes
    local = {Path(f.input).relative_to(pooled["lib"]).as_posix(): f
             for f in pooled["report"].files}
    for f in report.files:
        want = local[f.input.rpartition("/lib/")[2]]
        assert (f.status, f.bytes_in, f.bytes_out) == (want.status, want.bytes_in, want.bytes_out)
    assert _memory_digest(fs, f"{root}/lib") == {n: (pooled["lib"] / n).read_bytes()
                                                 for n in URL_NAMES}
    # --skip-existing asks the filesystem
    fs.rm_file(f"{root}/out/humanoid.glb")
    again = batch.run_batch(COMPRESS, [lib], out, jobs=1, skip_existing=True, quiet=True)
    assert [f.status for f in again.files] == ["ok", "failed", "skipped"]
    assert again.files[2].bytes_out == len(written["walk/deep/humanoid.gltf"])
    assert _memory_digest(fs, f"{root}/out") == written


def test_url_plan_globs_collisions_and_overwrites(memory_fs, tmp_path: Path) -> None:
    fs, root = memory_fs
    fs.pipe({f"{root}/lib/{p}": b"x" for p in ("a/one.glb", "a/b/two.glb", "three.glb",
                                                "a/.hidden.glb", "notes.txt")})
    lib, out = f"memory://{root}/lib", f"memory://{root}/out"
    jobs = batch.plan([f"{lib}/a/**/*.glb", f"{lib}/three.glb"], out)
    assert [(j.input, j.output) for j in jobs] == [
        (f"memory://{root}/lib/a/b/two.glb", f"memory://{root}/out/b/two.glb"),
        (f"memory://{root}/lib/a/one.glb", f"memory://{root}/out/one.glb"),
        (f"memory://{root}/lib/three.glb", f"memory://{root}/out/three.glb")]
    assert len(batch.plan([f"{lib}/three.glb", f"memory://{root}/lib/three.glb"], out)) == 1
    fs.pipe_file(f"{root}/lib/three.bvh", b"HIERARCHY\n")
    with pytest.raises(UsageError, match="two inputs would write the same output"):
        batch.plan([lib], out)
    fs.rm_file(f"{root}/lib/three.bvh")
    with pytest.raises(UsageError, match="refusing to overwrite the input"):
        batch.plan([lib], lib)
    fs.pipe_file(f"{root}/lib/out/old.glb", b"x")  # an --out-dir inside the inputs is not read
    assert all("old.glb" not in j.input for j in batch.plan([lib], f"{lib}/out"))
    with pytest.raises(UsageError, match="no such file or directory"):
        batch.plan([f"{lib}/missing"], out)
    with pytest.raises(UsageError, match="no files match"):
        batch.plan([f"{lib}/*.nope"], out)
    with pytest.raises(UsageError, match=r"memory:// URLs live in this process only"):
        batch.run_batch(COMPRESS, [lib], out, jobs=2, quiet=True)
    assert not fs.exists(f"{root}/out")
    # a file:// URL and a local path are one file
    shutil.copy(SAMPLES / "humanoid.glb", tmp_path / "h.glb")
    assert len(batch.plan([tmp_path / "h.glb", f"file://{tmp_path}/h.glb"], out)) == 1
    with pytest.raises(UsageError, match="refusing to overwrite the input"):
        batch.plan([f"file://{tmp_path}/h.glb"], tmp_path)


def test_file_urls_on_a_process_pool_give_the_local_bytes(pooled, tmp_path: Path) -> None:
    pytest.importorskip("fsspec", reason="fsspec not installed (animtool[dask])")
    lib, out = tmp_path / "lib", tmp_path / "out"
    for n in URL_NAMES[:3]:
        (lib / n).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(pooled["lib"] / n, lib / n)
    report = batch.run_batch(COMPRESS, [f"file://{lib}"], f"file://{out}", jobs=2, quiet=True)
    assert [f.status for f in report.files] == ["ok", "ok"]
    assert all(f.worker != f"pid {os.getpid()}" for f in report.files)  # workers opened them
    assert _digest(out) == {n: _digest(pooled["out"])[n] for n in URL_NAMES[:3]}
    assert not list(out.rglob(".*"))  # no temporary names left


def test_dask_in_process_cluster_reads_and_writes_memory_urls(pooled, memory_fs) -> None:
    distributed = pytest.importorskip(
        "distributed", reason="dask.distributed not installed (pip install 'animtool[dask]')")
    fs, root = memory_fs
    names = ("humanoid.glb", "broken/corrupt.glb")
    fs.pipe({f"{root}/lib/{n}": (pooled["lib"] / n).read_bytes() for n in names})
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        report = batch.run_batch(COMPRESS, [f"memory://{root}/lib"], f"memory://{root}/out",
                                 scheduler=cluster.scheduler_address, quiet=True)
    assert [f.status for f in report.files] == ["ok", "failed"]
    assert _memory_digest(fs, f"{root}/out") == {
        "humanoid.glb": (pooled["out"] / "humanoid.glb").read_bytes()}


def test_url_gltf_buffers_stay_inside_its_folder(memory_fs, monkeypatch) -> None:
    fs, root = memory_fs
    doc = json.loads((SAMPLES / "humanoid.gltf").read_bytes())
    bin_bytes = (SAMPLES / "humanoid.bin").read_bytes()
    files = {f"{root}/x.bin": bin_bytes}
    for name, uri in (("up.gltf", "../x.bin"), ("net.gltf", "https://example.com/x.bin"),
                      ("gone.gltf", "gone.bin")):
        doc["buffers"][0]["uri"] = uri
        files[f"{root}/lib/{name}"] = json.dumps(doc).encode()
    fs.pipe(files)
    read: list[str] = []
    real = type(fs).cat_file
    monkeypatch.setattr(type(fs), "cat_file", lambda self, path, *a, **k: (
        read.append(path), real(self, path, *a, **k))[1])
    report = batch.run_batch(COMPRESS, [f"memory://{root}/lib"], f"memory://{root}/out",
                             jobs=1, quiet=True)
    assert f"{root}/x.bin" not in read  # never read, nor anything from the network
    messages = {f.input.rpartition("/")[2]: f.error["message"] for f in report.failed}
    lib = f"memory://{root}/lib"
    assert messages == {
        "up.gltf": f"{lib}/up.gltf: Refusing URI '../x.bin': it points outside the asset's "
                   "folder (at /buffers/0/uri)",
        "net.gltf": f"{lib}/net.gltf: Refusing URI 'https://example.com/x.bin': only relative "
                    "paths inside the asset's folder are read (at /buffers/0/uri)",
        "gone.gltf": f"{lib}/gone.gltf: Missing buffer file 'gone.bin' (expected "
                     f"{lib}/gone.bin) (at /buffers/0/uri)"}


def test_url_uri_rule_is_the_local_rule(tmp_path: Path) -> None:
    from animtool.errors import InputError
    from animtool.io.container import resolve_local_uri
    from animtool.io.fsspec_paths import resolve_uri

    for uri in ("a.bin", "sub/a.bin", "./a.bin", "sub/../a.bin", "a%20b.bin", "C:/x.bin", "",
                "../x.bin", "sub/../../x.bin", "%2e%2e/x.bin", "..%2Fx.bin", "/etc/passwd",
                "\\\\host\\x.bin", "http://h/x.bin", "https://h/x", "file:///x.bin",
                "a%00.bin"):
        try:
            local = resolve_local_uri(uri, tmp_path, "/buffers/0/uri")
        except InputError:
            assert resolve_uri(uri) is None, uri
        else:
            assert resolve_uri(uri) == local.relative_to(tmp_path.resolve()).as_posix(), uri


def test_url_writes_are_whole_or_nothing(tmp_path: Path, monkeypatch) -> None:
    fsspec = pytest.importorskip("fsspec", reason="fsspec not installed (animtool[dask])")
    from animtool.errors import OutputError
    from animtool.io.fsspec_paths import write_url

    out = f"file://{tmp_path}/o"
    write_url({f"{out}/a.bin": b"bin", f"{out}/a.gltf": b"{}"})
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["a.bin", "a.gltf"]

    def broken(self, *args, **kwargs):
        raise OSError("disk on fire")

    monkeypatch.setattr(fsspec.implementations.local.LocalFileSystem, "mv", broken)
    with pytest.raises(OutputError, match=r"Cannot write .*/b\.glb: disk on fire"):
        write_url({f"{out}/b.glb": b"glb"})
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["a.bin", "a.gltf"]
