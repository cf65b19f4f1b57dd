"""The bookkeeping of ``benchmarks/compress_vs_peers.py`` on hand-built inputs: the speed
criterion's choice of files, the skip reason for files without animation, and the node TRS put
back on a peer decoder's output."""

from __future__ import annotations

import json
import struct
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))
import compress_vs_peers as B  # noqa: E402  (a script folder, on the path above)


def _glb(path: Path, doc: dict[str, Any], payload: bytes) -> None:
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    payload += b"\0" * (-len(payload) % 4)
    chunks = (struct.pack("<II", len(text), 0x4E4F534A) + text
              + struct.pack("<II", len(payload), 0x004E4942) + payload)
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks)


def _result(name: str, size: int, ours: float | None, peer: float | None) -> dict[str, Any]:
    def tool(t: float | None) -> dict[str, Any]:
        return {"status": "failed", "wall_s": None} if t is None else {"status": "ok",
                                                                        "wall_s": t}
    return {"asset": f"/x/{name}", "file_bytes": size,
            "tools": {B.SPEED_OURS: tool(ours), B.SPEED_PEER: tool(peer)}}


def test_speed_criterion_takes_the_lower_median_and_the_two_largest() -> None:
    results = [_result("a.glb", 10, 1.0, 2.0), _result("b.glb", 40, 3.0, 2.0),
               _result("c.glb", 20, 1.0, 4.0), _result("d.glb", 30, 2.0, 2.0),
               _result("e.glb", 99, None, 1.0)]
    speed = B.speed_criterion(results)
    picked = [(f["role"], f["asset"], f["ratio"]) for f in speed["files"]]
    # both ran on a, c, d, b (sizes 10, 20, 30, 40): lower median c, largest b then d
    assert picked == [("median", "c.glb", 0.25), ("largest 1", "b.glb", 1.5),
                      ("largest 2", "d.glb", 1.0)]
    assert speed["left_out"] == ["e.glb"]
    assert speed["holds"] is False
    assert B.speed_criterion(results[:1])["holds"] is True


def test_files_without_animation_have_a_reason() -> None:
    assert B.no_animation(SimpleNamespace(clips=[])) == "no animation"
    empty = SimpleNamespace(tracks=[])
    assert "all empty" in B.no_animation(SimpleNamespace(clips=[empty, empty]))
    assert B.no_animation(SimpleNamespace(clips=[SimpleNamespace(tracks=[1])])) is None


def test_restore_node_transforms_puts_back_what_the_decoder_dropped(tmp_path: Path) -> None:
    written = {"asset": {"version": "2.0"},
               "nodes": [{"name": "a", "scale": [1.000007, 1.0, 0.999996]},
                         {"name": "b", "translation": [0.0, 2e-6, 0.0]}, {"name": "c"}]}
    decoded = {"asset": {"version": "2.0"}, "extra": 1,
               "nodes": [{"name": "a"}, {"name": "b", "rotation": [0, 0, 0, 1]},
                         {"name": "c"}]}
    payload = bytes(range(7))
    _glb(tmp_path / "w.glb", written, b"")
    _glb(tmp_path / "d.glb", decoded, payload)
    assert B.restore_node_transforms(tmp_path / "w.glb", tmp_path / "d.glb") == 2
    doc = B.read_gltf_json(tmp_path / "d.glb")
    assert doc["nodes"] == written["nodes"] and doc["extra"] == 1
    data = (tmp_path / "d.glb").read_bytes()
    assert struct.unpack_from("<I", data, 8)[0] == len(data)
    json_len = struct.unpack_from("<I", data, 12)[0]
    bin_len, kind = struct.unpack_from("<II", data, 20 + json_len)
    assert (bin_len, kind) == (8, 0x004E4942)
    assert data[28 + json_len:28 + json_len + 7] == payload
    assert B.restore_node_transforms(tmp_path / "w.glb", tmp_path / "d.glb") == 0
    decoded["nodes"].pop()
    _glb(tmp_path / "d.glb", decoded, payload)
    assert B.restore_node_transforms(tmp_path / "w.glb", tmp_path / "d.glb") is None
