"""Print issue 20's before/after table: the skate inside stance per clip and foot, measured by
``stance_measure`` (never the pass's report), for every asset ``test_foot_lock_real`` covers.

    cd <worktree> && PYTHONPATH=$PWD:$PWD/tests /work/venv/bin/python -m passes.foot_lock_table
"""

from __future__ import annotations

import tempfile

import pytest
from passes import stance_measure as m
from passes.test_foot_lock_real import ASSETS, _locked, _pass_foot


def main() -> None:
    print(f"{'asset':<11} {'clip':<21} {'foot':<18} {'cores':>5} {'steps':>5} {'stances':>7} "
          f"{'before (h)':>10} {'after (h)':>10} {'cut':>7}")
    with tempfile.TemporaryDirectory() as folder:
        for key, (_, clips, feet) in ASSETS.items():
            try:
                src, out, report = _locked(key, folder)
            except pytest.skip.Exception as exc:
                print(f"{key:<11} skipped: {exc}")
                continue
            for clip in clips:
                contacts = next(c for c in report.clips if c.name == clip).contacts
                for foot, r in zip(feet, m.skate(src, out, clip, feet), strict=True):
                    mine = sum(c.foot == _pass_foot(src, report, foot[0]) for c in contacts)
                    steps = len(m.steps(src, clip, foot))
                    print(f"{key:<11} {clip[-21:]:<21} {r.foot:<18} {len(r.cores):>5} "
                          f"{steps:>5} {mine:>7} {r.before_h:>10.4f} {r.after_h:>10.6f} "
                          f"{100 * r.cut:>6.1f}%")


if __name__ == "__main__":
    main()
