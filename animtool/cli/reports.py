"""Validation reports: text, JSON (the Khronos report shape) and JUnit XML.

Every writer takes the same :class:`FileReport` list and returns the whole document as a string.
Strings that come from files (paths, names inside messages) are made safe for each format:
one line for text, valid XML 1.0 characters for JUnit, plain UTF-8 for JSON.
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from animtool import __version__
from animtool.validate import ERROR, WARNING, Issue, cap_issues, counts, severity_name

FAIL_LEVELS = {"error": ERROR, "warning": WARNING}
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


def json_report(reports: Sequence[FileReport], fail_on: str) -> str:
    """``{"reports": [Khronos report per file], "summary": {...}}``."""
    doc = {"reports": [khronos_report(r) for r in reports],
           "summary": totals(reports, fail_on)}
    return json.dumps(doc, indent=2, ensure_ascii=False) + "\n"


def _x(text: str) -> str:
    return _XML_BAD.sub("?", text)


def junit_report(reports: Sequence[FileReport], fail_on: str) -> str:
    """JUnit XML: one ``<testcase>`` per file; a ``<failure>`` when it fails ``fail_on``.

    Every listed issue is in the case's failure text (failed files) or ``<system-out>``.
    """
    t = totals(reports, fail_on)
    seconds = f"{sum(r.seconds for r in reports):.3f}"
    root = ET.Element("testsuites", name="animtool validate", tests=str(t["files"]),
                      failures=str(t["failed"]), errors="0", time=seconds)
    suite = ET.SubElement(root, "testsuite", name="animtool validate", tests=str(t["files"]),
                          failures=str(t["failed"]), errors="0", skipped="0", time=seconds)
    props = ET.SubElement(suite, "properties")
    ET.SubElement(props, "property", name="validator", value=VALIDATOR_VERSION)
    ET.SubElement(props, "property", name="fail-on", value=fail_on)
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
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, "unicode") + "\n"


WRITERS = {"json": json_report, "junit": junit_report}
