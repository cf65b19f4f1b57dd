"""batch: one pipeline over many files, on a process pool or a Dask cluster.

``animtool batch PIPELINE.toml INPUTS... --out-dir DIR`` (see :func:`run_batch`):

- **Inputs** are files, directories (searched recursively for .glb, .gltf and .bvh; symlinked
  directories are not followed) and globs (``'lib/**/*.glb'``). Each output keeps the input's
  path relative to the directory given (or to a glob's fixed prefix, or just its name for a file)
  under DIR, with the same extension (``.bvh`` becomes ``.glb``). The plan is checked before any
  file is touched: two inputs with one output, or an output that is an input, are usage errors;
  files under DIR are never taken as inputs.
- **URLs**: inputs and DIR may be fsspec URLs (``s3://bucket/lib``, ``gs://...``,
  ``file:///shared/lib``, ``memory://...``; fsspec comes with ``animtool[dask]``, and each
  protocol may need its own package, such as ``s3fs``: a missing one is a one-line usage error
  before any work). Folders are listed with ``fs.find`` and globs with ``fs.glob``, with the same
  layout, checks and order as local ones; a glTF's buffers and images are read beside it by the
  local rule (inside its folder, never from the network), ``.bvh``/``.fbx`` through a temporary
  local copy; outputs (a ``.gltf`` with its ``.bin``) are written whole (see
  :mod:`animtool.io.fsspec_paths`). Workers open the URLs themselves. ``memory://`` lives in
  one process: it runs with ``jobs=1`` or an in-process Dask cluster only.
- **Isolation**: each file is loaded, run through the pipeline and written on its own; a file
  that fails is recorded (file, pass or stage, message) and the rest go on. Outputs are written
  to temporary files renamed into place, so a failure or an interrupt leaves no partial file.
- **Where it runs**: in-process (``jobs=1``), a process pool of ``jobs`` workers (each holds one
  file at a time), or a Dask distributed cluster (``scheduler``: an address such as
  ``tcp://HOST:8786``, or a ``distributed.Client``; optional extra ``animtool[dask]``). Dask
  workers read and write the paths themselves, so inputs and DIR must be on a file system they
  share, at the same absolute paths, or be URLs they can open (``s3://...``).
- **Interrupts** (Ctrl-C): pool workers ignore SIGINT and finish the file they hold; files not
  started are dropped. ``skip_existing`` then resumes, skipping every file whose output exists.
- **Progress** on stderr: a live bar (done, rate, ETA) on a terminal, plain lines every
  ``interval`` seconds otherwise (CI); failures are printed as they happen.
- **Report**: per file its status (``ok``, ``failed``, ``skipped``), time, sizes in and out and
  each pass's figures; as text, JSON or JUnit XML (:data:`WRITERS`).
"""

from __future__ import annotations

import glob
import importlib.util
import json
import multiprocessing
import os
import shutil
import signal
import sys
import tempfile
import time
import uuid
import xml.etree.ElementTree as ET
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any, TextIO

from animtool import __version__
from animtool.errors import AnimtoolError, OutputError, UsageError
from animtool.io import fsspec_paths as fsp
from animtool.io.anyformat import SUFFIXES
from animtool.pipeline import (
    FileRun,
    Pipeline,
    StageFailed,
    StepFailed,
    StepReport,
    check_output,
    output_files,
    parse_pipeline,
    run_file,
    run_pipeline,
)

DASK_HINT = "install the dask extra: pip install 'animtool[dask]'"
_GLOB_CHARS = frozenset("*?[")
OK, FAILED, SKIPPED, NOT_RUN = "ok", "failed", "skipped", "not run"


class BatchFailed(AnimtoolError):
    """Some file of a batch failed (exit 1); the report lists which and why."""

    exit_code = 1


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C during a batch; ``report`` has the files done (the rest are ``not run``)."""

    def __init__(self, report: BatchReport) -> None:
        super().__init__("batch interrupted")
        self.report = report


# ---------------------------------------------------------------------------- the plan
@dataclass(frozen=True)
class Job:
    """One file of a batch: ``input``/``output`` as shown, ``src``/``dst`` absolute (a URL
    stays the URL)."""

    index: int
    input: str
    output: str
    src: str
    dst: str


def cpu_count() -> int:
    """CPUs this process may run on (the default ``--jobs``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return max(1, os.cpu_count() or 1)


def _inside(path: str, root: str) -> bool:
    return path == root or path.startswith(root.rstrip(os.sep) + os.sep)


def _walk(root: str, exclude: str) -> list[str]:
    """Supported files under ``root``, sorted, not following symlinked directories."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        dirnames[:] = sorted(d for d in dirnames
                             if not _inside(os.path.realpath(os.path.join(dirpath, d)), exclude))
        out += [os.path.join(dirpath, n) for n in sorted(filenames)
                if n.lower().endswith(SUFFIXES) and not n.startswith(".")]
    return out


def _glob_base(pattern: str, posix: bool = False) -> str:
    """The directory part of a glob before its first wildcard (``lib`` for ``lib/**/*.glb``);
    ``posix``: ``/``-separated whatever the OS (a path on a URL's filesystem)."""
    flavor = PurePosixPath if posix else Path
    parts = flavor(pattern).parts
    fixed = []
    for part in parts[:-1]:
        if _GLOB_CHARS & set(part):
            break
        fixed.append(part)
    return str(flavor(*fixed)) if fixed else "."


def expand_inputs(inputs: Iterable[str | Path], out_dir: str | Path) -> list[tuple[str, str]]:
    """``(path, relative output path)`` for INPUTS: files, directories and globs.

    Files under ``out_dir`` are left out of directories and globs. The same file named twice
    is taken once. UsageError for an argument that names nothing. URL arguments give URLs
    (:func:`animtool.io.fsspec_paths.expand`).
    """
    out_dir = str(out_dir)
    out_url = fsp.is_url(out_dir)
    out_local = fsp.local_path(out_dir) if out_url else out_dir
    out_real = os.path.realpath(out_local) if out_local is not None else "\0"  # "\0": no path
    out_key = fsp.key(out_dir) if out_url else os.path.normcase(out_real)
    found: list[tuple[str, str]] = []
    for arg in map(str, inputs):
        if fsp.is_url(arg):
            urls, named = fsp.expand(arg, out_key, SUFFIXES, _GLOB_CHARS,
                                      lambda p: _glob_base(p, posix=True))
            if not named:
                raise UsageError(f"no files match {arg!r}" if _GLOB_CHARS & set(arg) else
                                 f"no such file or directory: {arg!r}")
            found += urls
            continue
        if os.path.lexists(arg):
            matches, base = [arg], None
        elif _GLOB_CHARS & set(arg):
            matches = sorted(glob.glob(arg, recursive=True))
            if not matches:
                raise UsageError(f"no files match {arg!r}")
            base = _glob_base(arg)
        else:
            raise UsageError(f"no such file or directory: {arg!r}")
        for m in matches:
            if os.path.isdir(m):
                if os.path.islink(m) and base is None:
                    raise UsageError(f"{m!r} is a symlink to a directory; name its target")
                if os.path.islink(m):
                    continue
                files = _walk(m, out_real)
                if not files and base is None:
                    raise UsageError(f"no .glb, .gltf or .bvh files under {m!r}")
                root = m if base is None else base
                found += [(f, os.path.relpath(f, root)) for f in files]
            elif base is not None:
                if not m.lower().endswith(SUFFIXES) or _inside(os.path.realpath(m), out_real):
                    continue
                found.append((m, os.path.relpath(m, base)))
            else:
                found.append((m, os.path.basename(m)))
    seen: set[str] = set()
    unique = []
    for path, rel in found:
        key = fsp.key(path) if fsp.is_url(path) else os.path.realpath(path)
        if key not in seen:
            seen.add(key)
            unique.append((path, rel))
    if not unique:
        raise UsageError("no .glb, .gltf or .bvh files to process")
    return unique


def output_name(rel: str) -> str:
    """The output's relative path: the input's, with ``.glb`` for anything but glTF."""
    path = Path(rel)
    return str(path if path.suffix.lower() in (".glb", ".gltf") else path.with_suffix(".glb"))


def _key(location: str) -> str:
    """What two names of one file share: the real path, or the URL as fsspec spells it."""
    return (fsp.key(location) if fsp.is_url(location) else
            os.path.normcase(os.path.realpath(location)))


def _output_files(dst: str) -> list[str]:
    """The files an output writes (``.gltf`` also writes a ``.bin`` beside it)."""
    if not fsp.is_url(dst):
        return [str(f) for f in output_files(Path(dst))]
    stem, dot, suffix = dst.rpartition(".")
    return [dst, f"{stem}.bin"] if dot and suffix.lower() == "gltf" else [dst]


def require_urls(inputs: Iterable[str | Path], out_dir: str | Path) -> None:
    """One-line UsageError when a URL among ``inputs`` or ``out_dir`` cannot be opened here
    (fsspec or the protocol's package not installed)."""
    for location in (*map(str, inputs), str(out_dir)):
        if fsp.is_url(location):
            fsp.require(location)


def plan(inputs: Iterable[str | Path], out_dir: str | Path) -> list[Job]:
    """The jobs of a batch, checked: no two inputs share an output, no output is an input."""
    inputs = list(inputs)
    require_urls(inputs, out_dir)
    pairs = expand_inputs(inputs, out_dir)
    jobs = []
    for i, (path, rel) in enumerate(pairs):
        if fsp.is_url(str(out_dir)):
            dst = fsp.join(str(out_dir), output_name(rel))
            absolute = dst
        else:
            dst = str(Path(out_dir) / output_name(rel))
            absolute = os.path.abspath(dst)
        jobs.append(Job(i, path, dst, path if fsp.is_url(path) else os.path.abspath(path),
                        absolute))
    owners: dict[str, Job] = {}
    clashes = []
    for job in jobs:
        for f in _output_files(job.dst):
            key = _key(f)
            if key in owners:
                clashes.append(f"{owners[key].input} and {job.input} -> {f}")
            owners[key] = job
    if clashes:
        more = f" (and {len(clashes) - 3} more)" if len(clashes) > 3 else ""
        raise UsageError(f"two inputs would write the same output: {'; '.join(clashes[:3])}"
                         f"{more}; rename one or run them into different --out-dir")
    sources = {_key(j.src): j for j in jobs}
    over = [(sources[k], owners[k]) for k in owners if k in sources]
    if over:
        src, job = over[0]
        raise UsageError(f"refusing to overwrite the input {src.input} (the output of "
                         f"{job.input}); choose an --out-dir outside the inputs")
    return jobs


# ---------------------------------------------------------------------------- one file
@dataclass
class FileResult:
    """What happened to one file. ``error``: ``{"stage", "pass", "index", "message"}``."""

    index: int
    input: str
    output: str
    status: str
    seconds: float = 0.0
    bytes_in: int = 0
    bytes_out: int | None = None
    passes: list[dict[str, Any]] = field(default_factory=list)
    error: dict[str, Any] | None = None
    worker: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "index"}


_PIPELINES: dict[str, Pipeline] = {}


def _pipeline(data: dict[str, Any]) -> Pipeline:
    """The pipeline for ``data``, parsed once per worker."""
    key = json.dumps(data, sort_keys=True, default=str)
    if key not in _PIPELINES:
        _PIPELINES[key] = parse_pipeline(data, "<batch pipeline>")
    return _PIPELINES[key]


def _size(path: str) -> int:
    if fsp.is_url(path):
        return fsp.size(path)
    try:
        return os.path.getsize(path)
    except OSError:
        return 0


def process_job(pipeline_data: dict[str, Any], job: Job) -> FileResult:
    """Run the pipeline on one job's file (in a worker); every error becomes the result."""
    start = time.perf_counter()
    result = FileResult(job.index, job.input, job.output, FAILED, bytes_in=_size(job.src),
                        worker=f"pid {os.getpid()}")
    try:
        if fsp.is_url(job.src) or fsp.is_url(job.dst):
            run: FileRun | UrlRun = run_url_file(_pipeline(pipeline_data), job.src, job.dst)
        else:
            run = run_file(_pipeline(pipeline_data), job.src, job.dst, make_dirs=True)
    except StepFailed as exc:
        result.error = {"stage": "pass", "pass": exc.pass_name, "index": exc.index,
                        "message": exc.detail}
    except StageFailed as exc:
        result.error = {"stage": exc.stage, "pass": None, "index": None, "message": str(exc)}
    except AnimtoolError as exc:
        result.error = {"stage": "pipeline", "pass": None, "index": None, "message": str(exc)}
    except Exception as exc:  # isolate the file whatever happened; the rest go on
        result.error = {"stage": "internal", "pass": None, "index": None,
                        "message": f"internal error: {type(exc).__name__}: {exc}"}
    else:
        result.status = OK
        result.bytes_in = run.bytes_in
        result.bytes_out = run.bytes_out
        result.passes = [s.as_dict(full=False) for s in run.steps]
    result.seconds = time.perf_counter() - start
    return result


@dataclass
class UrlRun:
    """One file through a pipeline when its input or output is a URL (as :class:`FileRun`)."""

    steps: list[StepReport]
    written: list[str]
    bytes_in: int
    bytes_out: int


def run_url_file(pipeline: Pipeline, src: str, dst: str) -> UrlRun:
    """:func:`animtool.pipeline.run_file` for a URL input or output (the other may be local).

    The asset is read as :func:`animtool.io.fsspec_paths.load_url` says, and saved by the usual
    writer into a private temporary folder, whose files are then written to ``dst`` whole
    (:func:`animtool.io.fsspec_paths.write_url`): the bytes are those of a local run. Errors as
    ``run_file``'s: :class:`StageFailed` (load, save), :class:`StepFailed` (a pass).
    """
    from animtool.io import save
    from animtool.io.anyformat import load_any

    check_output(Path(dst.rpartition("/")[2]))
    with tempfile.TemporaryDirectory(prefix="animtool-batch-") as tmp:
        try:
            if fsp.is_url(src):
                read = fsp.load_url(src, Path(tmp) / "in")
                asset, sources, bytes_in = read.asset, read.sources, read.bytes_in
            else:
                asset = load_any(src)
                files = [Path(src), *(getattr(asset.source, "buffer_files", None) or [])]
                sources = [str(p) for p in files]
                bytes_in = sum(p.stat().st_size for p in files if p.is_file())
        except AnimtoolError as exc:
            raise StageFailed("load", exc) from exc
        taken = {_key(s) for s in sources}
        clash = [f for f in _output_files(dst) if _key(f) in taken]
        if clash:
            raise StageFailed("save", OutputError(
                f"Refusing to overwrite the input {clash[0]}: name another output"))
        result, steps = run_pipeline(asset, pipeline)
        try:
            if fsp.is_url(dst):
                out = Path(tmp) / "out"
                out.mkdir()
                local = save(result, out / dst.rpartition("/")[2], meshopt=pipeline.write_mode)
                blobs = {dst.rpartition("/")[0] + "/" + p.name: p.read_bytes() for p in local}
                fsp.write_url(blobs)
                written = list(blobs)
                bytes_out = sum(map(len, blobs.values()))
            else:
                Path(dst).parent.mkdir(parents=True, exist_ok=True)
                local = save(result, Path(dst), meshopt=pipeline.write_mode)
                written = [str(p) for p in local]
                bytes_out = sum(p.stat().st_size for p in local)
        except AnimtoolError as exc:
            raise StageFailed("save", exc) from exc
        except OSError as exc:
            raise StageFailed("save", OutputError(f"Cannot write {dst}: {exc}")) from exc
    return UrlRun(steps, written, bytes_in, bytes_out)


def _failed(job: Job, stage: str, message: str) -> FileResult:
    return FileResult(job.index, job.input, job.output, FAILED, bytes_in=_size(job.src),
                      error={"stage": stage, "pass": None, "index": None, "message": message})


# ---------------------------------------------------------------------------- executors
OnResult = Callable[[FileResult], None]


def _run_serial(data: dict[str, Any], jobs: Sequence[Job], on_result: OnResult) -> None:
    for job in jobs:
        on_result(process_job(data, job))


def _init_worker() -> None:
    """Pool workers leave Ctrl-C to the parent, which lets them finish the file they hold."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _mp_context() -> Any:
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:
        # never fork this (maybe threaded) process: workers fork from a server process that
        # imported animtool once, so they start fast
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["animtool.batch"])
        return ctx
    return multiprocessing.get_context("spawn")


# One worker per core and one file per worker: BLAS thread pools in the workers would only
# oversubscribe the cores (21 files, 2 jobs on 2 cores: 1.28x over 1 job with them, 1.83x
# without).
_WORKER_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def _single_threaded_workers() -> Iterator[None]:
    """Workers (and the fork server) started inside get one BLAS thread, unless the user set
    the variables; the parent's environment is restored afterwards."""
    added = [k for k in _WORKER_ENV if k not in os.environ]
    for key in added:
        os.environ[key] = "1"
    try:
        yield
    finally:
        for key in added:
            os.environ.pop(key, None)


def _run_pool(data: dict[str, Any], jobs: Sequence[Job], workers: int,
              on_result: OnResult, log: Callable[[str], None]) -> None:
    with _single_threaded_workers():
        _run_pool_inner(data, jobs, workers, on_result, log)


def _run_pool_inner(data: dict[str, Any], jobs: Sequence[Job], workers: int,
                    on_result: OnResult, log: Callable[[str], None]) -> None:
    """Up to ``2 x workers`` files in flight; a pool that breaks (a worker killed) is replaced,
    and the files it held are tried once more before they count as failed."""
    queue: deque[tuple[Job, int]] = deque((j, 0) for j in jobs)
    while queue:
        broken: list[tuple[Job, int]] = []
        executor = ProcessPoolExecutor(workers, mp_context=_mp_context(),
                                       initializer=_init_worker)
        flight: dict[Future[FileResult], tuple[Job, int]] = {}
        try:
            while queue or flight:
                while queue and len(flight) < 2 * workers and not broken:
                    job, tries = queue.popleft()
                    try:
                        flight[executor.submit(process_job, data, job)] = (job, tries)
                    except BrokenProcessPool:  # broke before a future could tell
                        broken.append((job, tries))
                if not flight:
                    break
                done, _ = wait(flight, return_when=FIRST_COMPLETED)
                for fut in done:
                    job, tries = flight.pop(fut)
                    try:
                        on_result(fut.result())
                    except BrokenProcessPool:
                        broken.append((job, tries))
                if broken and not flight:
                    break
        except KeyboardInterrupt:
            log(f"interrupted: letting {len(flight)} file(s) in progress finish; the rest "
                "are not started (rerun with --skip-existing to resume)")
            executor.shutdown(wait=True, cancel_futures=True)
            raise
        finally:
            executor.shutdown(wait=True, cancel_futures=True)
        for job, tries in reversed(broken):
            if tries >= 1:
                on_result(_failed(job, "worker", "the worker process died while processing "
                                                 "this file (killed or crashed), twice"))
            else:
                queue.appendleft((job, tries + 1))
        if broken:
            log(f"a worker process died; retrying {sum(t == 0 for _, t in broken)} file(s) in "
                "a new pool")


def require_dask() -> Any:
    """The ``distributed`` module, or a one-line UsageError telling which extra to install."""
    if importlib.util.find_spec("distributed") is None:
        raise UsageError(f"--scheduler needs Dask distributed; {DASK_HINT}")
    import distributed

    return distributed


def _run_dask(data: dict[str, Any], jobs: Sequence[Job], scheduler: Any,
              on_result: OnResult, log: Callable[[str], None]) -> None:
    distributed = require_dask()
    own = not isinstance(scheduler, distributed.Client)
    if own:
        try:
            client = distributed.Client(scheduler, timeout="20s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise UsageError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    else:
        client = scheduler
    batch = uuid.uuid4().hex[:8]
    futures: dict[Any, Job] = {}
    try:
        for job in jobs:
            fut = client.submit(process_job, data, job, pure=False,
                                key=f"animtool-batch-{batch}-{job.index}")
            futures[fut] = job
        for fut in distributed.as_completed(list(futures), loop=client.loop):
            job = futures[fut]
            try:
                result = fut.result()
            except Exception as exc:  # the task itself never raises: a worker was lost
                result = _failed(job, "worker", f"Dask task failed: {type(exc).__name__}: "
                                                f"{exc}")
            on_result(result)
    except KeyboardInterrupt:
        log("interrupted: cancelling the files not finished on the cluster")
        client.cancel(list(futures))
        raise
    finally:
        if own:
            client.close()


# ---------------------------------------------------------------------------- progress
def _clock_text(seconds: float) -> str:
    h, rest = divmod(round(seconds), 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    """Progress of a batch on a stream: a live bar on a terminal, periodic lines otherwise.

    ``tty``: ``None`` asks the stream. ``interval``: seconds between plain lines (the first and
    last always appear) or between redraws of the bar, which is cut to the terminal's width.
    """

    def __init__(self, total: int, stream: TextIO | None = None, tty: bool | None = None,
                 interval: float | None = None, width: int = 28,
                 clock: Callable[[], float] = time.monotonic,
                 columns: int | None = None) -> None:
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        if tty is None:
            isatty = getattr(self.stream, "isatty", None)
            tty = bool(isatty()) if callable(isatty) else False
        self.tty = tty
        self.interval = interval if interval is not None else (0.1 if tty else 10.0)
        self.width = width
        self.columns = columns  # of the terminal (None: asked when drawing)
        self.clock = clock
        self.start_time = clock()
        self.last = -float("inf")
        self.done = self.failed = self.skipped = 0
        self._drawn = False

    # counts
    def counts_text(self) -> str:
        elapsed = self.clock() - self.start_time
        worked = self.done - self.skipped
        rate = worked / elapsed if elapsed > 0 else 0.0
        left = self.total - self.done
        eta = _clock_text(left / rate) if rate > 0 else "?"
        fail = f", {self.failed} failed" if self.failed else ""
        skip = f", {self.skipped} skipped" if self.skipped else ""
        return (f"{self.done}/{self.total} files{fail}{skip}, {rate:.2f} files/s, "
                f"ETA {eta}, {_clock_text(elapsed)} elapsed")

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()

    def _bar(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        filled = round(frac * self.width)
        line = f"[{'#' * filled}{'.' * (self.width - filled)}] {frac:4.0%} {self.counts_text()}"
        columns = self.columns or shutil.get_terminal_size((120, 24)).columns
        return f"\r{line[:max(columns - 1, 20)]}\x1b[K"  # one row, or \r cannot redraw it

    def start(self, what: str) -> None:
        self.start_time = self.clock()
        self.message(f"batch: {what}")
        self.show(force=True)

    def message(self, line: str) -> None:
        """A line of its own (a failure), above the bar on a terminal."""
        if self.tty and self._drawn:
            self._write("\r\x1b[K" + line + "\n")
            self._write(self._bar())
        else:
            self._write(line + "\n")

    def show(self, force: bool = False) -> None:
        now = self.clock()
        if not force and now - self.last < self.interval:
            return
        self.last = now
        if self.tty:
            self._write(self._bar())
            self._drawn = True
        else:
            self._write(f"batch: {self.counts_text()}\n")

    def advance(self, result: FileResult) -> None:
        self.done += 1
        if result.status == FAILED:
            self.failed += 1
            self.message(f"batch: FAILED {result.input}: {error_text(result.error)}")
        elif result.status == SKIPPED:
            self.skipped += 1
        self.show(force=self.done == self.total)

    def close(self) -> None:
        if self.tty and self._drawn:
            self._write("\n")
            self._drawn = False


class _Quiet(Progress):
    def _write(self, text: str) -> None:
        pass


# ---------------------------------------------------------------------------- the batch
@dataclass
class BatchReport:
    """Every file of a batch, in input order, with the pipeline and how it ran."""

    files: list[FileResult]
    pipeline: dict[str, Any]
    pipeline_source: str
    jobs: int | None
    scheduler: str | None
    seconds: float

    def count(self, status: str) -> int:
        return sum(f.status == status for f in self.files)

    @property
    def failed(self) -> list[FileResult]:
        return [f for f in self.files if f.status == FAILED]

    def summary(self) -> dict[str, Any]:
        worked = len(self.files) - self.count(SKIPPED)
        return {
            "files": len(self.files), "ok": self.count(OK), "failed": self.count(FAILED),
            "skipped": self.count(SKIPPED), "not_run": self.count(NOT_RUN),
            "seconds": self.seconds,
            "files_per_second": worked / self.seconds if self.seconds > 0 else 0.0,
            "bytes_in": sum(f.bytes_in for f in self.files),
            "bytes_out": sum(f.bytes_out or 0 for f in self.files),
            "jobs": self.jobs, "scheduler": self.scheduler,
        }

    def as_dict(self) -> dict[str, Any]:
        return {"animtool": __version__, "pipeline_source": self.pipeline_source,
                "pipeline": self.pipeline, "files": [f.as_dict() for f in self.files],
                "summary": self.summary()}


def run_batch(pipeline: Pipeline, inputs: Iterable[str | Path], out_dir: str | Path, *,
              jobs: int | None = None, scheduler: Any = None, skip_existing: bool = False,
              progress: Progress | None = None, quiet: bool = False) -> BatchReport:
    """Run ``pipeline`` on every input file, writing under ``out_dir`` (see module docstring).

    ``jobs``: worker processes (default: the CPU count; 1 runs in this process). ``scheduler``:
    a Dask scheduler address or ``distributed.Client`` (``jobs`` is then ignored). Returns the
    report; files that failed are in it (the caller decides the exit code).
    """
    if jobs is not None and jobs < 1:
        raise UsageError(f"--jobs: expected >= 1, got {jobs}")
    if scheduler is not None:
        require_dask()
    all_jobs = plan(inputs, out_dir)
    workers = min(jobs or cpu_count(), len(all_jobs))
    if scheduler is None and workers > 1 and any(
            fsp.is_url(loc) and "memory" in fsp.protocols(loc)
            for loc in (str(out_dir), *(j.src for j in all_jobs))):
        raise UsageError("memory:// URLs live in this process only: run them with --jobs 1 "
                         "(or a Dask cluster in this process)")
    if fsp.is_url(str(out_dir)):
        fsp.makedirs(str(out_dir))
    else:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
    results: dict[int, FileResult] = {}
    if progress is None:
        progress = (_Quiet if quiet else Progress)(len(all_jobs))
    start = time.perf_counter()
    where = (f"Dask scheduler {_scheduler_name(scheduler)}" if scheduler is not None else
             f"{workers} job{'s' if workers != 1 else ''}")
    count = len(pipeline.steps)
    progress.start(f"{len(all_jobs)} files, {count} pass{'es' if count != 1 else ''} "
                   f"({', '.join(s.name for s in pipeline.steps)}), {where}")

    def on_result(result: FileResult) -> None:
        results[result.index] = result
        progress.advance(result)

    todo = []
    for job in all_jobs:
        if skip_existing and (fsp.exists(job.dst) if fsp.is_url(job.dst) else
                              os.path.exists(job.dst)):
            on_result(FileResult(job.index, job.input, job.output, SKIPPED,
                                 bytes_in=_size(job.src), bytes_out=_size(job.dst)))
        else:
            todo.append(job)
    data = pipeline.data()

    def report() -> BatchReport:
        files = [results.get(j.index) or FileResult(j.index, j.input, j.output, NOT_RUN,
                                                    bytes_in=_size(j.src)) for j in all_jobs]
        return BatchReport(files, data, pipeline.source,
                           None if scheduler is not None else workers,
                           _scheduler_name(scheduler) if scheduler is not None else None,
                           time.perf_counter() - start)

    try:
        if not todo:
            pass
        elif scheduler is not None:
            _run_dask(data, todo, scheduler, on_result, progress.message)
        elif workers <= 1 or len(todo) == 1:
            _run_serial(data, todo, on_result)
        else:
            _run_pool(data, todo, min(workers, len(todo)), on_result, progress.message)
    except KeyboardInterrupt:
        progress.close()
        raise BatchInterrupted(report()) from None
    finally:
        progress.close()
    return report()


def _scheduler_name(scheduler: Any) -> str:
    if isinstance(scheduler, str):
        return scheduler
    address = getattr(getattr(scheduler, "scheduler", None), "address", None)
    return str(address or scheduler)


# ---------------------------------------------------------------------------- reports
def error_text(error: dict[str, Any] | None) -> str:
    if not error:
        return ""
    where = (f"pass[{error['index']}] {error['pass']}" if error.get("pass") else
             error.get("stage", "error"))
    return f"{where}: {error['message']}"


def _bytes_text(n: int | None) -> str:
    if n is None:
        return "-"
    for unit, size in (("GB", 1 << 30), ("MB", 1 << 20), ("kB", 1 << 10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n} B"


def _pass_texts(f: FileResult) -> list[str]:
    from animtool.pipeline import registry

    out = []
    for p in f.passes:
        spec = registry().get(p["pass"])
        describe = spec.describe if spec is not None and spec.describe else None
        try:
            text = describe(p["summary"]) if describe else json.dumps(p["summary"])
        except (KeyError, TypeError, ValueError):
            text = json.dumps(p["summary"])
        out.append(f"pass[{p['index']}] {p['pass']}: {text}")
    return out


def summary_line(report: BatchReport) -> str:
    s = report.summary()
    verdict = "FAILED" if s["failed"] else "ok"
    where = f"Dask {s['scheduler']}" if s["scheduler"] else f"{s['jobs']} jobs"
    if s["not_run"]:
        verdict = "INTERRUPTED"
    not_run = f", {s['not_run']} not run" if s["not_run"] else ""
    return (f"batch: {verdict}: {s['files']} files: {s['ok']} ok, {s['failed']} failed, "
            f"{s['skipped']} skipped{not_run} in {s['seconds']:.1f} s ({s['files_per_second']:.2f} "
            f"files/s, {where}); {_bytes_text(s['bytes_in'])} -> {_bytes_text(s['bytes_out'])}")


def text_report(report: BatchReport) -> str:
    """A line per file (and one per pass), then the summary line."""
    from animtool.cli.reports import display

    lines = []
    for f in report.files:
        if f.status == OK:
            lines.append(f"ok       {f.seconds:7.2f} s  {display(f.input)} -> "
                         f"{display(f.output)}  {_bytes_text(f.bytes_in)} -> "
                         f"{_bytes_text(f.bytes_out)}")
            lines += [f"           {display(t)}" for t in _pass_texts(f)]
        elif f.status == SKIPPED:
            lines.append(f"skipped             {display(f.input)} (output exists: "
                         f"{display(f.output)})")
        elif f.status == NOT_RUN:
            lines.append(f"not run             {display(f.input)} (interrupted)")
        else:
            lines.append(f"FAILED   {f.seconds:7.2f} s  {display(f.input)}: "
                         f"{display(error_text(f.error))}")
    lines.append(summary_line(report))
    return "\n".join(lines) + "\n"


def json_report(report: BatchReport) -> str:
    return json.dumps(report.as_dict(), indent=2, ensure_ascii=False, default=str) + "\n"


def junit_report(report: BatchReport) -> str:
    """JUnit XML: a ``<testcase>`` per file; ``<failure>`` when it failed (type: the pass or
    stage), ``<skipped>`` when its output existed, the pass figures in ``<system-out>``."""
    from animtool.cli.reports import display

    s = report.summary()
    seconds = f"{report.seconds:.3f}"
    counts = {"tests": str(s["files"]), "failures": str(s["failed"]), "errors": "0"}
    root = ET.Element("testsuites", name="animtool batch", time=seconds, **counts)
    suite = ET.SubElement(root, "testsuite", name="animtool batch",
                          skipped=str(s["skipped"] + s["not_run"]),
                          time=seconds, **counts)
    props = ET.SubElement(suite, "properties")
    ET.SubElement(props, "property", name="animtool", value=__version__)
    ET.SubElement(props, "property", name="pipeline", value=display(report.pipeline_source))
    ET.SubElement(props, "property", name="passes",
                  value=", ".join(p["name"] for p in report.pipeline["pass"]))
    for f in report.files:
        case = ET.SubElement(suite, "testcase", name=display(f.input), classname="animtool.batch",
                             file=display(f.input), time=f"{f.seconds:.3f}")
        if f.status == FAILED:
            err = f.error or {}
            failure = ET.SubElement(case, "failure", type=display(err.get("pass") or
                                                                  err.get("stage", "error")),
                                    message=display(error_text(err)))
            failure.text = display(error_text(err))
        elif f.status == SKIPPED:
            ET.SubElement(case, "skipped", message=display(f"output exists: {f.output}"))
        elif f.status == NOT_RUN:
            ET.SubElement(case, "skipped", message="not run: the batch was interrupted")
        else:
            lines = [f"{f.input} -> {f.output}: {f.bytes_in} -> {f.bytes_out} bytes",
                     *_pass_texts(f)]
            ET.SubElement(case, "system-out").text = "\n".join(display(x) for x in lines)
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, "unicode") + "\n"


WRITERS: dict[str, Callable[[BatchReport], str]] = {
    "text": text_report, "json": json_report, "junit": junit_report,
}
