"""File formats. The only package that reads or writes files or knows glTF's JSON layout."""

from animtool.io.gltf import load, load_bytes
from animtool.io.writer import save, to_bytes

__all__ = ["load", "load_bytes", "save", "to_bytes"]
