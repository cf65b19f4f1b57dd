"""Child process of :func:`animtool.io.fbx._read`: read one FBX file with ufbx, send it back.

``python -m animtool.io.fbx_worker PATH FPS GEOMETRY`` (FPS empty for the file's rate,
GEOMETRY ``1`` or ``0``) writes ``pickle(("ok", data))`` or ``pickle(("error", (kind,
message)))`` to stdout, kind ``"input"`` or ``"usage"``. A crash of ufbx ends only this
process; the parent reports it as one line.
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    from animtool.errors import UsageError
    from animtool.io.fbx import FbxError, read_here

    path, fps, geometry = argv
    try:
        data = read_here(Path(path), float(fps) if fps else None, geometry == "1")
        out: tuple[str, object] = ("ok", data)
    except UsageError as exc:
        out = ("error", ("usage", str(exc)))
    except FbxError as exc:
        out = ("error", ("input", str(exc)))
    sys.stdout.buffer.write(pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL))
    sys.stdout.buffer.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
