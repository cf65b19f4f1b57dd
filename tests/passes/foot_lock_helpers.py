"""A copy of the sample humanoid whose leg bones have names that mean nothing, for foot-lock's
named legs (``--leg``): auto-detection cannot find its feet, the geometry is the sample's."""

from __future__ import annotations

import json
import struct
from pathlib import Path

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"

# leg bone -> a name with no side, leg, foot or hips word in it
RENAMED = {
    "LeftUpLeg": "Gadget", "LeftLeg": "Sprocket", "LeftFoot": "Widget", "LeftToeBase": "Cog",
    "RightUpLeg": "Gizmo", "RightLeg": "Doohickey", "RightFoot": "Whatsit",
    "RightToeBase": "Bauble",
}
LEFT_LEG = ("Gadget", "Sprocket", "Widget")  # thigh, shin, foot
RIGHT_LEG = ("Gizmo", "Doohickey", "Whatsit")


def renamed_humanoid(path: Path, renames: dict[str, str] | None = None) -> Path:
    """Write the sample humanoid to ``path`` (.glb) with nodes renamed in its glTF JSON."""
    renames = RENAMED if renames is None else renames
    data = SAMPLE.read_bytes()
    magic, version, _length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2
    size, kind = struct.unpack_from("<I4s", data, 12)
    assert kind == b"JSON"
    doc = json.loads(data[20:20 + size])
    for node in doc["nodes"]:
        node["name"] = renames.get(node.get("name", ""), node.get("name"))
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + size:]  # the BIN chunk, as it was
    body = struct.pack("<I4s", len(text), b"JSON") + text + rest
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
    return path
