"""Test helper around three.js, the independent player
(``../shared/tools/peers/threejs_sample.mjs``).

The script loads a file with three's GLTFLoader, plays its clips with an AnimationMixer and
writes every bone's (``--all-nodes``: every node's) world position and ``matrixWorld`` per time
as JSON (see its header). This module finds Node, three.js (``$PEERS_PREFIX``, default
``/opt/peers``, where ``.ci/run`` and ``install-peers.sh`` put it) and the script, and runs it.

Import it from tests as ``import threejs`` (pytest has ``pythonpath = ["tests"]``); mark a test
module with ``pytestmark = threejs.needed`` to skip it, with the reason, when something is
missing (CI installs everything and fails on the skip).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

PEERS = Path(os.environ.get("PEERS_PREFIX") or "/opt/peers")
SCRIPT = Path(__file__).resolve().parents[1].parent / "shared" / "tools" / "peers" / \
    "threejs_sample.mjs"
NODE = shutil.which("node")

MISSING = [what for what, ok in (
    ("node (not on PATH)", NODE is not None),
    (f"three.js ({PEERS / 'node_modules' / 'three'})", (PEERS / "node_modules" / "three").is_dir()),
    (f"sampling script ({SCRIPT})", SCRIPT.is_file()),
) if not ok]
needed = pytest.mark.skipif(bool(MISSING), reason=f"three.js check needs {', '.join(MISSING)}")


def play(path: Path, out: Path, *args: str, timeout: float = 600) -> dict[str, Any]:
    """The script's JSON for ``path`` (``args``: ``--clip``, ``--times``, ``--n``,
    ``--all-nodes``), written to ``out`` and read back."""
    if MISSING:
        pytest.skip(f"three.js check needs {', '.join(MISSING)}")
    proc = subprocess.run([str(NODE), str(SCRIPT), str(path), *args, "--out", str(out)],
                          capture_output=True, text=True, timeout=timeout, check=False,
                          env={**os.environ, "PEERS_PREFIX": str(PEERS)})
    assert proc.returncode == 0, f"threejs_sample.mjs failed on {path.name}:\n{proc.stderr}"
    return json.loads(out.read_text())
