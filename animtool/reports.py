"""Reports and progress, shared by the CLI and batch: text, JSON and JUnit XML writers.

- **Validation** (``animtool validate``): every writer takes the same :class:`FileReport` list
  and returns the whole document as a string (JSON in the Khronos report shape).
- **Batch** (``animtool batch``): the same three formats of a batch report (one entry per file:
  status, time, sizes, each pass's figures; duck-typed, see ``animtool.batch.report``).
- **Progress** (:class:`Progress`): a live bar (done, rate, ETA) on a terminal, plain lines
  every ``interval`` seconds otherwise (CI); failures are printed as they happen.

Strings that come from files (paths, names inside messages) are made safe for each format:
one line for text, valid XML 1.0 characters for JUnit, plain UTF-8 for JSON.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TextIO

from animtool import __version__
from animtool.validate import ERROR, WARNING, Issue, cap_issues, counts, severity_name

if TYPE_CHECKING:  # the batch's report types (batch imports this module, not the reverse)
    from animtool.batch.job import FileResult
    from animtool.batch.report import BatchReport

FAIL_LEVELS = {"error": ERROR, "warning": WARNING}
OK, FAILED, SKIPPED, NOT_RUN = "ok", "failed", "skipped", "not run"  # a batch file's status
VALIDATOR_VERSION = f"animtool {__version__}"

# characters XML 1.0 cannot hold at all (even escaped)
_XML_BAD = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


@dataclass(frozen=True)
class FileReport:
    """The issues of one file: all of them (after config), and the messages to print."""

    path: str
    issues: tuple[Issue, ...]
    seconds: float = 0.0
    max_issues: int | None = None

    @property
    def messages(self) -> list[Issue]:
        return cap_issues(self.issues, self.max_issues)[0]

    @property
    def truncated(self) -> bool:
        return cap_issues(self.issues, self.max_issues)[1]

    @property
    def counts(self) -> dict[str, int]:
        return counts(self.issues)

    def failed(self, fail_on: str) -> bool:
        level = FAIL_LEVELS[fail_on]
        return any(i.severity <= level for i in self.issues)

    @property
    def mime_type(self) -> str:
        return "model/gltf-binary" if self.path.lower().endswith(".glb") else "model/gltf+json"


def display(text: str) -> str:
    """A path or message fit for any report: valid Unicode, no control characters."""
    text = text.encode("utf-8", "replace").decode("utf-8")
    return "".join(ch if ch.isprintable() else "?" for ch in text)


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def count_text(c: dict[str, int]) -> str:
    parts = [_plural(c["numErrors"], "error"), _plural(c["numWarnings"], "warning")]
    if c["numInfos"]:
        parts.append(_plural(c["numInfos"], "info"))
    if c["numHints"]:
        parts.append(_plural(c["numHints"], "hint"))
    return ", ".join(parts)


def issue_line(path: str, issue: Issue) -> str:
    """``PATH POINTER: severity CODE: message (fix: hint)`` on one line."""
    where = f"{display(path)}{' ' + display(issue.pointer) if issue.pointer else ''}"
    hint = f" (fix: {issue.hint})" if issue.hint else ""
    return (f"{where}: {severity_name(issue.severity)} {issue.code}: "
            f"{display(issue.message)}{hint}")


def totals(reports: Sequence[FileReport], fail_on: str) -> dict[str, Any]:
    total = {"numErrors": 0, "numWarnings": 0, "numInfos": 0, "numHints": 0}
    for r in reports:
        for key, value in r.counts.items():
            total[key] += value
    return {"files": len(reports), "failed": sum(r.failed(fail_on) for r in reports),
            "failOn": fail_on, **total}


def summary_line(reports: Sequence[FileReport], fail_on: str) -> str:
    t = totals(reports, fail_on)
    verdict = "FAILED" if t["failed"] else "ok"
    return (f"validate: {verdict}: {_plural(t['files'], 'file')}, {t['failed']} failed "
            f"(fail-on {fail_on}); {count_text(t)}")


def text_report(reports: Sequence[FileReport], fail_on: str, verbose: bool = False) -> str:
    """One line per issue (infos and hints only when ``verbose``), a line per file, a summary."""
    lines = []
    for r in reports:
        messages = r.messages
        shown = [i for i in messages if verbose or i.severity <= WARNING]
        status = "FAILED" if r.failed(fail_on) else "ok"
        notes = []
        if len(shown) < len(messages):
            notes.append("infos/hints not listed (-v lists them)")
        if r.truncated:
            notes.append(f"{len(r.issues) - len(messages)} not listed (--max-issues)")
        more = "; " + "; ".join(notes) if notes else ""
        lines.append(f"{display(r.path)}: {status} ({count_text(r.counts)}{more})")
        lines.extend(f"  {issue_line(r.path, i)}" for i in shown)
    lines.append(summary_line(reports, fail_on))
    return "\n".join(lines) + "\n"


def khronos_report(r: FileReport) -> dict[str, Any]:
    """The Khronos glTF-Validator report shape for one file."""
    return {
        "uri": display(r.path),
        "mimeType": r.mime_type,
        "validatorVersion": VALIDATOR_VERSION,
        "issues": {
            **r.counts,
            "messages": [_message(i) for i in r.messages],
            "truncated": r.truncated,
        },
    }


def _message(issue: Issue) -> dict[str, Any]:
    d = issue.to_dict()
    d["message"] = display(d["message"])
    d["pointer"] = display(d["pointer"])
    return d


def _json_text(doc: Any) -> str:
    return json.dumps(doc, indent=2, ensure_ascii=False, default=str) + "\n"


def json_report(reports: Sequence[FileReport], fail_on: str) -> str:
    """``{"reports": [Khronos report per file], "summary": {...}}``."""
    return _json_text({"reports": [khronos_report(r) for r in reports],
                       "summary": totals(reports, fail_on)})


def _x(text: str) -> str:
    return _XML_BAD.sub("?", text)


def junit_report(reports: Sequence[FileReport], fail_on: str) -> str:
    """JUnit XML: one ``<testcase>`` per file; a ``<failure>`` when it fails ``fail_on``.

    Every listed issue is in the case's failure text (failed files) or ``<system-out>``.
    """
    t = totals(reports, fail_on)
    root, suite = _junit_suite("animtool validate", t["files"], t["failed"], 0,
                               sum(r.seconds for r in reports),
                               {"validator": VALIDATOR_VERSION, "fail-on": fail_on})
    for r in reports:
        case = ET.SubElement(suite, "testcase", name=_x(display(r.path)),
                             classname="animtool.validate", file=_x(display(r.path)),
                             time=f"{r.seconds:.3f}")
        body = "\n".join(_x(issue_line(r.path, i)) for i in r.messages)
        if r.truncated:
            body += f"\n({len(r.issues) - len(r.messages)} more issues not listed)"
        if r.failed(fail_on):
            first = min(r.issues, key=lambda i: i.severity)  # errors first; one exists
            failure = ET.SubElement(case, "failure", type=first.code,
                                    message=_x(count_text(r.counts)))
            failure.text = body
        elif body:
            ET.SubElement(case, "system-out").text = body
    return _junit_text(root)


def _junit_suite(name: str, tests: int, failures: int, skipped: int, seconds: float,
                 properties: dict[str, str]) -> tuple[ET.Element, ET.Element]:
    """The ``<testsuites>`` root and its one ``<testsuite>`` (with ``<properties>``)."""
    counts = {"tests": str(tests), "failures": str(failures), "errors": "0"}
    root = ET.Element("testsuites", name=name, **counts, time=f"{seconds:.3f}")
    suite = ET.SubElement(root, "testsuite", name=name, **counts, skipped=str(skipped),
                          time=f"{seconds:.3f}")
    props = ET.SubElement(suite, "properties")
    for key, value in properties.items():
        ET.SubElement(props, "property", name=key, value=value)
    return root, suite


def _junit_text(root: ET.Element) -> str:
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, "unicode") + "\n"


WRITERS = {"json": json_report, "junit": junit_report}


# ---------------------------------------------------------------------------- batch reports
def error_text(error: dict[str, Any] | None) -> str:
    """``pass[I] NAME: message`` (or ``STAGE: message``) of a failed file's error."""
    if not error:
        return ""
    where = (f"pass[{error['index']}] {error['pass']}" if error.get("pass") else
             error.get("stage", "error"))
    return f"{where}: {error['message']}"


def bytes_text(n: int | None) -> str:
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


def batch_summary_line(report: BatchReport) -> str:
    s = report.summary()
    verdict = "FAILED" if s["failed"] else "ok"
    where = f"Dask {s['scheduler']}" if s["scheduler"] else f"{s['jobs']} jobs"
    if s["not_run"]:
        verdict = "INTERRUPTED"
    not_run = f", {s['not_run']} not run" if s["not_run"] else ""
    return (f"batch: {verdict}: {s['files']} files: {s['ok']} ok, {s['failed']} failed, "
            f"{s['skipped']} skipped{not_run} in {s['seconds']:.1f} s ({s['files_per_second']:.2f} "
            f"files/s, {where}); {bytes_text(s['bytes_in'])} -> {bytes_text(s['bytes_out'])}")


def batch_text_report(report: BatchReport) -> str:
    """A line per file (and one per pass), then the summary line."""
    lines = []
    for f in report.files:
        if f.status == OK:
            lines.append(f"ok       {f.seconds:7.2f} s  {display(f.input)} -> "
                         f"{display(f.output)}  {bytes_text(f.bytes_in)} -> "
                         f"{bytes_text(f.bytes_out)}")
            lines += [f"           {display(t)}" for t in _pass_texts(f)]
        elif f.status == SKIPPED:
            lines.append(f"skipped             {display(f.input)} (output exists: "
                         f"{display(f.output)})")
        elif f.status == NOT_RUN:
            lines.append(f"not run             {display(f.input)} (interrupted)")
        else:
            lines.append(f"FAILED   {f.seconds:7.2f} s  {display(f.input)}: "
                         f"{display(error_text(f.error))}")
    lines.append(batch_summary_line(report))
    return "\n".join(lines) + "\n"


def batch_json_report(report: BatchReport) -> str:
    return _json_text(report.as_dict())


def batch_junit_report(report: BatchReport) -> str:
    """JUnit XML: a ``<testcase>`` per file; ``<failure>`` when it failed (type: the pass or
    stage), ``<skipped>`` when its output existed, the pass figures in ``<system-out>``."""
    s = report.summary()
    root, suite = _junit_suite(
        "animtool batch", s["files"], s["failed"], s["skipped"] + s["not_run"], report.seconds,
        {"animtool": __version__, "pipeline": display(report.pipeline_source),
         "passes": ", ".join(p["name"] for p in report.pipeline["pass"])})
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
    return _junit_text(root)


BATCH_WRITERS: dict[str, Callable[[BatchReport], str]] = {
    "text": batch_text_report, "json": batch_json_report, "junit": batch_junit_report,
}


# ---------------------------------------------------------------------------- progress
def clock_text(seconds: float) -> str:
    """``M:SS`` or ``H:MM:SS``."""
    h, rest = divmod(round(seconds), 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    """Progress of many files on a stream: a live bar on a terminal, periodic lines otherwise.

    ``tty``: ``None`` asks the stream. ``interval``: seconds between plain lines (the first and
    last always appear) or between redraws of the bar, which is cut to the terminal's width.
    ``label`` starts every plain line (``batch: 3/10 files, ...``).
    """

    def __init__(self, total: int, stream: TextIO | None = None, tty: bool | None = None,
                 interval: float | None = None, width: int = 28,
                 clock: Callable[[], float] = time.monotonic,
                 columns: int | None = None, label: str = "batch") -> None:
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
        self.label = label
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
        eta = clock_text(left / rate) if rate > 0 else "?"
        fail = f", {self.failed} failed" if self.failed else ""
        skip = f", {self.skipped} skipped" if self.skipped else ""
        return (f"{self.done}/{self.total} files{fail}{skip}, {rate:.2f} files/s, "
                f"ETA {eta}, {clock_text(elapsed)} elapsed")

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
        self.message(f"{self.label}: {what}")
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
            self._write(f"{self.label}: {self.counts_text()}\n")

    def advance(self, result: FileResult) -> None:
        """One file done: ``result.status`` is OK, FAILED (printed with ``result.error``) or
        SKIPPED."""
        self.done += 1
        if result.status == FAILED:
            self.failed += 1
            self.message(f"{self.label}: FAILED {result.input}: {error_text(result.error)}")
        elif result.status == SKIPPED:
            self.skipped += 1
        self.show(force=self.done == self.total)

    def close(self) -> None:
        if self.tty and self._drawn:
            self._write("\n")
            self._drawn = False


class QuietProgress(Progress):
    """A Progress that writes nothing."""

    def _write(self, text: str) -> None:
        pass
