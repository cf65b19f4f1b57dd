"""validate.config: what one validation may cost (Limits) and which issues a user keeps
(Config: ignore, only, severity overrides; read from TOML), plus counting and capping issues."""

from __future__ import annotations

import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

from animtool.errors import UsageError
from animtool.io import container
from animtool.validate.rules import RULES, SEVERITY_BY_NAME, SEVERITY_NAMES, Issue


@dataclass(frozen=True)
class Limits:
    """Bounds on what one validation may cost.

    ``decode_budget`` bytes of decoded (float64) data per file on top of
    ``decode_factor`` x the bytes read; ``max_json_values`` values in the JSON; the pose checks
    sample at most ``max_pose_samples`` frames x bones.
    """

    max_file_bytes: int = container.MAX_FILE_BYTES
    max_json_values: int = 2_000_000
    decode_budget: int = 64 << 20  # bytes
    decode_factor: int = 4
    max_pose_samples: int = 400_000  # frames x bones
    explode_factor: float = 5.0  # x rest-pose extent


DEFAULT_LIMITS = Limits()


# ---------------------------------------------------------------------------- config
@dataclass(frozen=True)
class Config:
    """Which issues to keep and at what severity.

    ``ignore``: codes dropped. ``only``: when set, only these codes are kept (codes of files
    that could not be read at all are kept regardless, unless ignored). ``severity``: per-code
    severity overrides.
    """

    ignore: frozenset[str] = frozenset()
    only: frozenset[str] | None = None
    severity: Mapping[str, int] = field(default_factory=dict)

    def apply(self, issues: Iterable[Issue]) -> list[Issue]:
        out = []
        for issue in issues:
            if issue.code in self.ignore:
                continue
            rule = RULES.get(issue.code)
            if self.only is not None and issue.code not in self.only and not (rule and rule.fatal):
                continue
            if issue.code in self.severity:
                issue = replace(issue, severity=self.severity[issue.code])
            out.append(issue)
        return out

    def merged(self, ignore: Iterable[str] = (), only: Iterable[str] | None = None) -> Config:
        """This config with extra ignored codes and (when given) another only-list."""
        return Config(self.ignore | frozenset(ignore),
                      frozenset(only) if only is not None else self.only, self.severity)


def check_codes(codes: Iterable[str], where: str) -> list[str]:
    """Upper-cased codes; UsageError naming ``where`` for codes no rule has."""
    out = [c.strip().upper() for c in codes if c.strip()]
    unknown = sorted({c for c in out if c not in RULES})
    if unknown:
        raise UsageError(f"{where}: unknown issue code(s) {', '.join(unknown)} "
                         f"(known: {len(RULES)} codes; see 'animtool validate --list-rules')")
    return out


CONFIG_KEYS = ("ignore", "only", "severity", "fail_on", "max_issues")


def load_config(path: Path) -> tuple[Config, dict[str, Any]]:
    """Read a TOML config: ``(Config, extras)``; extras hold ``fail_on`` and ``max_issues``.

    Format::

        ignore = ["ANIMATION_UNNAMED"]
        only = ["ANIMATION_ROTATION_HEMISPHERE_FLIP"]   # optional
        fail_on = "warning"                              # optional
        max_issues = 50                                  # optional
        [severity]
        ANIMATION_TRACK_CONSTANT = "warning"
    """
    try:
        size = path.stat().st_size
        if size > 1 << 20:
            raise UsageError(f"{path}: config too large ({size} bytes, limit 1 MiB)")
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UsageError(f"{path}: no such config file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path}: cannot read config ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{path}: invalid TOML ({exc})") from None
    unknown = sorted(set(data) - set(CONFIG_KEYS))
    if unknown:
        raise UsageError(f"{path}: unknown key(s) {', '.join(unknown)}; expected "
                         f"{', '.join(CONFIG_KEYS)}")

    def code_list(key: str) -> list[str] | None:
        value = data.get(key)
        if value is None:
            return None
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise UsageError(f"{path}: expected '{key}' to be a list of code strings, "
                             f"got {value!r}")
        return check_codes(value, f"{path}: {key}")

    ignore = code_list("ignore") or []
    only = code_list("only")
    overrides: dict[str, int] = {}
    sev = data.get("severity", {})
    if not isinstance(sev, dict):
        raise UsageError(f"{path}: expected a [severity] table, got {sev!r}")
    for code, level in sev.items():
        check_codes([code], f"{path}: severity")
        if not isinstance(level, str) or level.lower() not in SEVERITY_BY_NAME:
            raise UsageError(f"{path}: severity.{code}: expected one of "
                             f"{', '.join(SEVERITY_NAMES)}, got {level!r}")
        overrides[code.upper()] = SEVERITY_BY_NAME[level.lower()]
    extras: dict[str, Any] = {}
    if "fail_on" in data:
        if data["fail_on"] not in ("error", "warning"):
            raise UsageError(f"{path}: fail_on: expected 'error' or 'warning', "
                             f"got {data['fail_on']!r}")
        extras["fail_on"] = data["fail_on"]
    if "max_issues" in data:
        m = data["max_issues"]
        if isinstance(m, bool) or not isinstance(m, int) or m < 0:
            raise UsageError(f"{path}: max_issues: expected an integer >= 0, got {m!r}")
        extras["max_issues"] = m
    return Config(frozenset(ignore), frozenset(only) if only is not None else None,
                  MappingProxyType(overrides)), extras


def cap_issues(issues: Sequence[Issue], max_issues: int | None) -> tuple[list[Issue], bool]:
    """At most ``max_issues`` messages, most severe first (an error is never dropped to make
    room for a warning). Returns ``(kept, truncated)``; order is by severity, then as found."""
    ordered = sorted(issues, key=lambda i: i.severity)
    if max_issues is None or len(ordered) <= max_issues:
        return ordered, False
    return ordered[:max_issues], True


def counts(issues: Iterable[Issue]) -> dict[str, int]:
    """``numErrors``, ``numWarnings``, ``numInfos``, ``numHints`` as the Khronos report has."""
    n = [0, 0, 0, 0]
    for issue in issues:
        if 0 <= issue.severity <= 3:
            n[issue.severity] += 1
    return {"numErrors": n[0], "numWarnings": n[1], "numInfos": n[2], "numHints": n[3]}

