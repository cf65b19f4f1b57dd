"""The report of a batch: every file in input order, the pipeline, and how it ran.

The writers (text, JSON, JUnit XML) are :mod:`animtool.reports`'s, shared with the CLI.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from animtool import __version__
from animtool.batch.job import FileResult
from animtool.reports import (
    BATCH_WRITERS,
    FAILED,
    NOT_RUN,
    OK,
    SKIPPED,
    batch_json_report,
    batch_junit_report,
    batch_summary_line,
    batch_text_report,
    error_text,
)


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


WRITERS: dict[str, Callable[[BatchReport], str]] = BATCH_WRITERS
text_report = batch_text_report
json_report = batch_json_report
junit_report = batch_junit_report
summary_line = batch_summary_line

__all__ = ["WRITERS", "BatchReport", "error_text", "json_report", "junit_report",
           "summary_line", "text_report"]
