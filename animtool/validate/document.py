"""validate.document (stage 2a): the asset version, the top-level arrays (each item an object)
and the extension lists."""

from __future__ import annotations

from typing import Any

from animtool.validate.common import COLLECTIONS, show
from animtool.validate.state import State


def check(st: State) -> None:
    """Stage: asset version, ``st.col`` (every top-level array), extension lists."""
    _check_asset(st)
    st.col = {key: _collection(st, key) for key in COLLECTIONS}
    _check_extensions_required(st)


def _check_asset(st: State) -> None:
    info = st.doc.get("asset")
    if not isinstance(info, dict):
        st.add("ASSET_VERSION", f"Expected an 'asset' object with version '2.x', got "
                                f"{show(info)}", "/asset")
        return
    version = info.get("version")
    if not isinstance(version, str) or not version.startswith("2."):
        st.add("ASSET_VERSION", f"Expected asset.version '2.x' (a string), got "
                                f"{show(version)}", "/asset/version")


def _collection(st: State, key: str) -> list[dict[str, Any] | None]:
    value = st.doc.get(key, [])
    if not isinstance(value, list):
        st.add("TYPE_MISMATCH", f"Expected '{key}' to be an array, got "
                                f"{type(value).__name__}", f"/{key}")
        return []
    out: list[dict[str, Any] | None] = []
    for i, item in enumerate(value):
        if isinstance(item, dict):
            out.append(item)
        else:
            st.add("TYPE_MISMATCH", f"Expected an object, got {type(item).__name__}",
                   f"/{key}/{i}")
            out.append(None)
    return out


def _check_extensions_required(st: State) -> None:
    for key in ("extensionsUsed", "extensionsRequired"):
        value = st.doc.get(key)
        if value is not None and (not isinstance(value, list)
                                  or not all(isinstance(v, str) for v in value)):
            st.add("TYPE_MISMATCH", f"Expected '{key}' to be an array of strings, got "
                                    f"{show(value)}", f"/{key}")
