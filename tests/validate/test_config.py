"""Tests of ``animtool.validate.config``: the user config (ignore, only, severity overrides,
TOML), capping and counting issues, and the rule table.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from animtool.errors import UsageError
from animtool.validate import (
    ERROR,
    INFO,
    RULES,
    WARNING,
    Config,
    Issue,
    cap_issues,
    counts,
    load_config,
)


# ---------------------------------------------------------------------------- config and cap
def test_config_apply_ignore_only_severity():
    issues = [Issue("ANIMATION_UNNAMED", INFO, "m", "/animations/0"),
              Issue("ANIMATION_ROTATION_HEMISPHERE_FLIP", WARNING, "m", "/p"),
              Issue("GLB_INVALID", ERROR, "m")]
    cfg = Config(ignore=frozenset({"ANIMATION_UNNAMED"}),
                 severity={"ANIMATION_ROTATION_HEMISPHERE_FLIP": ERROR})
    assert [(i.code, i.severity) for i in cfg.apply(issues)] == [
        ("ANIMATION_ROTATION_HEMISPHERE_FLIP", ERROR), ("GLB_INVALID", ERROR)]
    only = Config(only=frozenset({"ANIMATION_UNNAMED"}))
    # a file that could not be read at all is never hidden by --only
    assert [i.code for i in only.apply(issues)] == ["ANIMATION_UNNAMED", "GLB_INVALID"]
    assert only.merged(ignore=["GLB_INVALID"]).apply(issues)[0].code == "ANIMATION_UNNAMED"


def test_load_config(tmp_path: Path):
    path = tmp_path / "v.toml"
    path.write_text('ignore = ["animation_unnamed"]\nfail_on = "warning"\nmax_issues = 3\n'
                    '[severity]\nANIMATION_TRACK_CONSTANT = "error"\n')
    cfg, extras = load_config(path)
    assert cfg.ignore == {"ANIMATION_UNNAMED"} and cfg.only is None
    assert cfg.severity == {"ANIMATION_TRACK_CONSTANT": ERROR}
    assert extras == {"fail_on": "warning", "max_issues": 3}


@pytest.mark.parametrize("text, message", [
    ("ignore = [\"NOPE\"]", "unknown issue code"),
    ("ignore = \"ANIMATION_UNNAMED\"", "list of code strings"),
    ("[severity]\nANIMATION_UNNAMED = \"fatal\"", "expected one of"),
    ("colour = 1", "unknown key"),
    ("fail_on = \"info\"", "fail_on"),
    ("max_issues = -1", "max_issues"),
    ("ignore = [", "invalid TOML"),
])
def test_load_config_rejects(tmp_path: Path, text: str, message: str):
    path = tmp_path / "v.toml"
    path.write_text(text)
    with pytest.raises(UsageError, match=message):
        load_config(path)


def test_cap_never_hides_an_error_behind_warnings():
    issues = [Issue("ANIMATION_UNNAMED", INFO, "i")] * 5 + \
             [Issue("ANIMATION_ZERO_LENGTH", WARNING, "w")] * 5 + [Issue("GLB_INVALID", ERROR, "e")]
    kept, truncated = cap_issues(issues, 3)
    assert truncated and [i.severity for i in kept] == [ERROR, WARNING, WARNING]
    assert counts(issues) == {"numErrors": 1, "numWarnings": 5, "numInfos": 5, "numHints": 0}
    assert cap_issues(issues, None) == (sorted(issues, key=lambda i: i.severity), False)


def test_every_rule_has_code_severity_and_one_line_hint():
    for code, rule in RULES.items():
        assert rule.code == code and code.isupper()
        assert rule.severity in (0, 1, 2, 3)
        assert rule.hint and "\n" not in rule.hint and len(rule.hint) < 120
        assert rule.summary and "\n" not in rule.summary
