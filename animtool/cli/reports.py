"""The validation report writers the ``validate`` command uses (they live in animtool.reports)."""

from animtool.reports import WRITERS, FileReport, display, summary_line, text_report

__all__ = ["WRITERS", "FileReport", "display", "summary_line", "text_report"]
