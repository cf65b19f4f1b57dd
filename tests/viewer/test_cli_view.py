"""``animtool view`` bad input: one line, exit 2, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from animtool.cli.main import main

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in args])
    out = capsys.readouterr()
    return int(exc.value.code or 0), out.out, out.err


def test_html_is_written_and_printed(tmp_path: Path, capsys) -> None:
    out = tmp_path / "v.html"
    code, stdout, _ = _run(capsys, "view", SAMPLE, "--html", out)
    assert code == 0 and stdout.strip() == str(out)
    text = out.read_text()
    assert "animtool-data" in text
    assert 'src="http' not in text and 'href="http' not in text  # (offline: see test_page)


def test_unknown_clip(tmp_path: Path, capsys) -> None:
    out = tmp_path / "v.html"
    code, _, err = _run(capsys, "view", SAMPLE, "--clip", "Dance", "--html", out)
    assert code == 2
    assert err.strip().splitlines() == [
        f"animtool: error: view: no clip 'Dance' in {SAMPLE} (clips: 'Idle', 'Walk', 'Run', "
        "'TurnLeft')"]
    assert not out.exists()


def test_unknown_clip_before_serving(capsys) -> None:
    code, stdout, err = _run(capsys, "view", SAMPLE, "--clip", "Dance", "--no-browser")
    assert code == 2 and "no clip 'Dance'" in err and stdout == ""


def test_html_over_an_input_is_refused(tmp_path: Path, capsys) -> None:
    copy = tmp_path / "h.glb"
    copy.write_bytes(SAMPLE.read_bytes())
    code, _, err = _run(capsys, "view", copy, "--html", copy)
    assert code == 2 and "would overwrite the input" in err
    assert copy.read_bytes() == SAMPLE.read_bytes()


def test_missing_and_unreadable_files(tmp_path: Path, capsys) -> None:
    code, _, err = _run(capsys, "view", tmp_path / "nope.glb", "--html", tmp_path / "v.html")
    assert code == 2 and len(err.strip().splitlines()) == 1
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    code, _, err = _run(capsys, "view", bad, "--html", tmp_path / "v.html")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "v.html").exists()


def test_bad_port(capsys) -> None:
    code, _, err = _run(capsys, "view", SAMPLE, "--port", "70000", "--no-browser")
    assert code == 2 and "--port" in err
