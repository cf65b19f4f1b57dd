"""look_at.report: what the look-at pass did, per clip (JSON-able)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


# ---------------------------------------------------------------------------- report
@dataclass
class ClipReport:
    """What look_at did to one clip. Angles in degrees, times in seconds.

    ``residual_max`` / ``residual_mean``: angle between the head's forward axis (from the eye)
    and the direction to the target, over the solved frames at full weight (after blend-in,
    before blend-out), measured on the baked clip; ``residual_between_max`` the same at the
    midpoints between those keys. ``goal_residual_max``: the same against the faded and weighted
    goal over every frame (0 up to float error unless the tip's limit bound). ``limit_bound``:
    per joint, the frames where its limit bound; ``max_added``: per joint, the largest added
    rotation (angle between the new and the original local rotation); ``share_error``: over
    the frames where no limit bound and the chain turned, the largest difference between a
    joint's fraction of the total added rotation and its weight share; ``max_step``: per joint,
    the largest change of its local rotation between consecutive baked keys, and
    ``source_max_step`` the same in the input.
    """

    name: str
    output_name: str
    skeleton_root: str
    chain: list[str]
    weights: list[float]
    shares: list[float]
    limits: list[float]
    forward: list[float]
    forward_label: str
    eye_offset: list[float]
    target: str
    window: list[float]
    blend_in: float
    blend_out: float
    reach: float
    frames: int = 0
    full_weight_frames: int = 0
    share_error: float = 0.0
    keys_before: int = 0
    keys_after: int = 0
    residual_max: float = 0.0
    residual_mean: float = 0.0
    residual_between_max: float = 0.0
    worst_time: float | None = None
    goal_residual_max: float = 0.0
    faded_frames: int = 0
    unreachable_frames: int = 0
    limit_bound: dict[str, int] = field(default_factory=dict)
    limit_bound_fraction: dict[str, float] = field(default_factory=dict)
    frames_limited: int = 0
    max_added: dict[str, float] = field(default_factory=dict)
    mean_added: dict[str, float] = field(default_factory=dict)
    max_step: dict[str, float] = field(default_factory=dict)
    source_max_step: dict[str, float] = field(default_factory=dict)
    solve_seconds: float = 0.0
    solve_fps: float = 0.0
    seconds: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class LookAtReport:
    rig_height: float
    options: dict[str, Any]
    clips: list[ClipReport]

    def as_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k != "clips"}
        out["clips"] = [c.as_dict() for c in self.clips]
        return out
