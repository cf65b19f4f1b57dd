"""run_batch: plan, run on the chosen executor with progress, and report."""

from __future__ import annotations

import os
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from animtool.batch.executors import require_dask, run_dask, run_pool, run_serial
from animtool.batch.job import FileResult, file_size
from animtool.batch.plan import cpu_count, plan
from animtool.batch.report import BatchReport
from animtool.errors import AnimtoolError, UsageError
from animtool.io import fsspec_paths as fsp
from animtool.pipeline import Pipeline
from animtool.reports import NOT_RUN, SKIPPED, Progress, QuietProgress


class BatchFailed(AnimtoolError):
    """Some file of a batch failed (exit 1); the report lists which and why."""

    exit_code = 1


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C during a batch; ``report`` has the files done (the rest are ``not run``)."""

    def __init__(self, report: BatchReport) -> None:
        super().__init__("batch interrupted")
        self.report = report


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
        progress = (QuietProgress if quiet else Progress)(len(all_jobs))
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
                                 bytes_in=file_size(job.src), bytes_out=file_size(job.dst)))
        else:
            todo.append(job)
    data = pipeline.data()
    payload = pipeline.worker_data()  # data, and the modules of passes outside the default

    def report() -> BatchReport:
        files = [results.get(j.index) or FileResult(j.index, j.input, j.output, NOT_RUN,
                                                    bytes_in=file_size(j.src)) for j in all_jobs]
        return BatchReport(files, data, pipeline.source,
                           None if scheduler is not None else workers,
                           _scheduler_name(scheduler) if scheduler is not None else None,
                           time.perf_counter() - start)

    try:
        if not todo:
            pass
        elif scheduler is not None:
            run_dask(payload, todo, scheduler, on_result, progress.message)
        elif workers <= 1 or len(todo) == 1:
            run_serial(payload, todo, on_result)
        else:
            run_pool(payload, todo, min(workers, len(todo)), on_result, progress.message)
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
