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
  ``interval`` seconds otherwise (CI); failures are printed as they happen
  (:class:`animtool.reports.Progress`, shared with the CLI).
- **Report**: per file its status (``ok``, ``failed``, ``skipped``), time, sizes in and out and
  each pass's figures; as text, JSON or JUnit XML (:data:`WRITERS`, from :mod:`animtool.reports`).

Modules: :mod:`~animtool.batch.plan` (inputs to jobs), :mod:`~animtool.batch.job` (one file in a
worker), :mod:`~animtool.batch.executors` (serial, process pool, Dask),
:mod:`~animtool.batch.report` (the report) and :mod:`~animtool.batch.run` (:func:`run_batch`).
"""

from animtool.batch.executors import DASK_HINT, require_dask
from animtool.batch.job import FileResult, UrlRun, process_job, run_url_file
from animtool.batch.plan import Job, cpu_count, expand_inputs, output_name, plan, require_urls
from animtool.batch.report import (
    WRITERS,
    BatchReport,
    error_text,
    json_report,
    junit_report,
    summary_line,
    text_report,
)
from animtool.batch.run import BatchFailed, BatchInterrupted, run_batch
from animtool.reports import FAILED, NOT_RUN, OK, SKIPPED, Progress

__all__ = [
    "DASK_HINT", "FAILED", "NOT_RUN", "OK", "SKIPPED", "WRITERS", "BatchFailed",
    "BatchInterrupted", "BatchReport", "FileResult", "Job", "Progress", "UrlRun", "cpu_count",
    "error_text", "expand_inputs", "json_report", "junit_report", "output_name", "plan",
    "process_job", "require_dask", "require_urls", "run_batch", "run_url_file", "summary_line",
    "text_report",
]
