"""File formats. The only package that reads or writes files or knows glTF's JSON layout.

:func:`load` reads every supported input by its extension (``.glb``/``.gltf`` as glTF, ``.bvh``
as motion capture, ``.fbx`` through ufbx; another extension is sniffed: text starting with
``HIERARCHY`` is BVH, anything else glTF), the same reader the commands use; BVH and FBX take
their import options as keywords (:func:`animtool.io.anyformat.load_any`).
"""

from animtool.io.anyformat import load_any as load
from animtool.io.gltf import load_bytes
from animtool.io.writer import save, to_bytes

__all__ = ["load", "load_bytes", "save", "to_bytes"]
