"""compress's report: what the pass did to each clip, and its text and batch summaries."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class ClipReport:
    """What compress did to one clip (errors in scene units)."""

    name: str
    tracks_before: int
    tracks_after: int
    keys_before: int
    keys_after: int
    bytes_before: int
    bytes_after: int
    max_error: float
    p99_error: float
    max_weights_error: float
    attempts: int
    stages: list[str] = field(default_factory=list)
    kept_original: bool = False

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class CompressReport:
    rig_height: float
    max_error: float
    shell: float
    weights_tolerance: float
    clips: list[ClipReport]
    warnings: list[str] = field(default_factory=list)  # one line each, printed on stderr
    jobs: int = 1  # processes the clips were compressed in; the written check uses as many

    def as_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k != "clips"}
        out["clips"] = [c.as_dict() for c in self.clips]
        out["bytes_before"] = sum(c.bytes_before for c in self.clips)
        out["bytes_after"] = sum(c.bytes_after for c in self.clips)
        return out



def report_lines(data: dict[str, Any]) -> list[str]:
    """The command's text report of :meth:`CompressReport.as_dict` (plus input/output)."""
    lines = [
        f"{data['input']} -> {data['output']}",
        f"bound {data['max_error']:.4g} scene units (rig height {data['rig_height']:.4g}), "
        f"shell {data['shell']:.4g}",
    ]
    width = max([4, *(len(c["name"]) for c in data["clips"])])
    lines.append(f"  {'clip':<{width}}  {'keys':>15}  {'bytes':>17}  {'max err':>9}  "
                 f"{'p99 err':>9}  stages")
    for c in data["clips"]:
        keys = f"{c['keys_before']}->{c['keys_after']}"
        size = f"{c['bytes_before']}->{c['bytes_after']}"
        stages = "kept as it came" if c["kept_original"] else ", ".join(c["stages"]) or "-"
        lines.append(f"  {c['name']:<{width}}  {keys:>15}  {size:>17}  {c['max_error']:9.3g}  "
                     f"{c['p99_error']:9.3g}  {stages}")
    before, after = data["bytes_before"], data["bytes_after"]
    ratio = after / before if before else 1.0
    lines.append(f"animation bytes {before} -> {after} ({ratio:.1%})")
    return lines


def summarize(d: dict[str, Any]) -> dict[str, Any]:
    """The few figures a batch report keeps of a compress report."""
    clips = d.get("clips", [])
    return {
        "clips": len(clips),
        "bytes_before": d.get("bytes_before", 0),
        "bytes_after": d.get("bytes_after", 0),
        "max_error": max((c["max_error"] for c in clips), default=0.0),
        "bound": d.get("max_error"),
        "kept_original": sum(bool(c.get("kept_original")) for c in clips),
    }


def describe(s: dict[str, Any]) -> str:
    """One line of :func:`summarize`'s figures."""
    before, after = s["bytes_before"], s["bytes_after"]
    ratio = f" ({after / before:.1%})" if before else ""
    kept = f", {s['kept_original']} kept as they came" if s["kept_original"] else ""
    return (f"bytes {before} -> {after}{ratio}, max error {s['max_error']:.3g} <= "
            f"{s['bound']:.3g}{kept}")
