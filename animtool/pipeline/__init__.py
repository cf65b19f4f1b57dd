"""pipeline: the pass registry, pipeline files (TOML), and a pipeline run on one asset or file.

Modules: ``forms`` (option specs without declarations, report summaries), ``registry``,
``parse``, ``run``, ``reference``; every public name is importable from here.

A pipeline is an ordered list of passes with their options, written as TOML::

    [[pass]]
    name = "root-motion"
    position = "xz"

    [[pass]]
    name = "compress"
    max_error = "0.1mm"

Option keys are the pass's CLI options with dashes as underscores (``--max-error`` ->
``max_error``, look-at's ``--as`` -> ``as``), with the same defaults, choices and ranges;
``animtool passes --reference`` prints every one. The per-run options of a command (input,
``-o``, ``--report``, ``--format``, ``--in-place``, ``--plot``) are not pipeline options. Options
that name a JSON file on the command line (look-at's ``--limits``, the ``--target-track`` of
look-at and ik) take that file's content inline in a pipeline (``limits = { Head = 70 }``):
batch re-reads the pipeline in worker processes and on Dask machines, where a path may not
exist.

**Registry** (:mod:`animtool.pipeline.registry`): one line per pass, a module path in
``PASSES``; the pass module is found complete from its protocol (``NAME``, its options
dataclass whose fields declare the options once with :func:`animtool.options.option`, ``run``,
optional hooks). The same declarations make each pass's command (``animtool.cli.pass_command``)
and ``animtool passes --reference`` (:mod:`animtool.pipeline.reference`).

**Validation** (:mod:`~animtool.pipeline.parse`). :func:`parse_pipeline` checks the whole
pipeline before any file is read:
unknown passes and options (with the valid ones listed), wrong types and out-of-range values,
and the pass's own ``problems()``. Every message carries its TOML path
(``pass[1].max_error: expected a length like '0.1mm', ... got 'fast'``); all are reported at once
in one :class:`PipelineError`.

**Running** (:mod:`~animtool.pipeline.run`). :func:`run_pipeline` runs the passes in order.
Between passes the asset goes through the writer and back (in memory), so each pass sees
exactly what a file written by the previous one would hold: ``animtool run`` on a pipeline
gives the bytes that running the same passes one by one through the CLI gives. A pass's
``finish`` hook (compress's post-write check) runs after it, as in its command. The file is
written in the writer mode of the last pass (compress with ``meshopt`` writes
EXT_meshopt_compression); a pass asking for a writer mode must therefore be the last one.
"""

from __future__ import annotations

from animtool.options import KINDS, LENGTH_HELP, OptionSpec, declared_options, option
from animtool.pipeline.forms import (
    RESERVED_KEYS,
    default_describe,
    default_summary,
    options_from_dataclass,
)
from animtool.pipeline.parse import (
    Pipeline,
    PipelineError,
    Step,
    build_options,
    from_passes,
    from_worker_data,
    load_pipeline,
    loads_pipeline,
    parse_pipeline,
)
from animtool.pipeline.reference import reference_toml
from animtool.pipeline.registry import (
    ENTRIES,
    PASSES,
    PassEntry,
    PassSpec,
    Registry,
    RegistryError,
    registry,
)
from animtool.pipeline.run import (
    FileRun,
    StageFailed,
    StepFailed,
    StepReport,
    check_output,
    output_files,
    roundtrip,
    run_file,
    run_pipeline,
    run_step,
)

__all__ = [
    "ENTRIES",
    "KINDS",
    "LENGTH_HELP",
    "PASSES",
    "RESERVED_KEYS",
    "FileRun",
    "OptionSpec",
    "PassEntry",
    "PassSpec",
    "Pipeline",
    "PipelineError",
    "Registry",
    "RegistryError",
    "StageFailed",
    "Step",
    "StepFailed",
    "StepReport",
    "build_options",
    "check_output",
    "declared_options",
    "default_describe",
    "default_summary",
    "from_passes",
    "from_worker_data",
    "load_pipeline",
    "loads_pipeline",
    "option",
    "options_from_dataclass",
    "output_files",
    "parse_pipeline",
    "reference_toml",
    "registry",
    "roundtrip",
    "run_file",
    "run_pipeline",
    "run_step",
]
