"""foot_lock's report: contacts per foot, per clip figures, and the contacts file the pass
writes (``--print-contacts``) and reads back (``--contacts``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass
class Contact:
    """One stance of one foot: frames (inclusive) and seconds; ``ground_velocity``: the
    ground's horizontal velocity under it (zero on travelling clips), scene units/s."""

    foot: str
    start_frame: int
    end_frame: int
    start: float  # s
    end: float  # s
    ground_velocity: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    blend_in: float = 0.0  # s, easing in before ``start`` (``blend``, or longer for a large hold)
    blend_out: float = 0.0  # s, easing out after ``end``

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class ClipReport:
    """What foot_lock did to one clip (scene units, seconds).

    ``skate_before`` / ``skate_after``: horizontal travel of planted feet summed over every
    contact (world space for travelling clips; in the frame moving at ``ground_speed`` along
    ``ground_direction`` for in-place ones). ``residual_max``: largest distance of a held foot
    from its hold point at full weight. ``frames``: frames sampled (keys and the grid).
    """

    name: str
    status: str  # "locked" or "skipped"
    reason: str = ""
    mode: str = ""
    ground_speed: float = 0.0
    ground_direction: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    frames: int = 0
    contacts: list[Contact] = field(default_factory=list)
    skate_before: float = 0.0
    skate_after: float = 0.0
    skate_cut: float = 0.0  # fraction of the skate removed
    residual_max: float = 0.0
    residual_mean: float = 0.0
    changed: list[str] = field(default_factory=list)
    resampled: list[str] = field(default_factory=list)
    keys_before: int = 0
    keys_after: int = 0
    seconds: float = 0.0
    feet_skate: list[dict[str, Any]] = field(default_factory=list)  # per foot: before, after
    hips_lowered: float = 0.0  # largest lowering of the hips by adjust_hips, scene units

    def as_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["contacts"] = [c.as_dict() for c in self.contacts]
        return out


@dataclass
class FootLockReport:
    rig_height: float
    height: float
    slow: float
    feet: list[dict[str, Any]]
    clips: list[ClipReport]
    contacts_toml: str = ""  # the stances as a contacts file (what --print-contacts writes)

    def as_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k not in ("clips", "contacts_toml")}
        out["clips"] = [c.as_dict() for c in self.clips]
        return out


def _toml_key(name: str) -> str:
    return name if all(c.isalnum() or c in "_-" for c in name) and name else \
        '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def contacts_toml(report: FootLockReport) -> str:
    """The stances of ``report`` as a contacts file (``--contacts`` reads it back)."""
    lines = ["# foot-lock contacts: per clip and foot, the stance intervals [start, end] in "
             "seconds.", "# Edit and give back with --contacts FILE.", ""]
    for c in report.clips:
        if not c.contacts and c.status != "locked":
            continue
        lines.append(f"[contacts.{_toml_key(c.name)}]")
        for f in report.feet:
            spans = [x for x in c.contacts if x.foot == f["foot"]]
            text = ", ".join(f"[{x.start:.4f}, {x.end:.4f}]" for x in spans)
            lines.append(f"{_toml_key(f['foot'])} = [{text}]")
        lines.append("")
    return "\n".join(lines)
