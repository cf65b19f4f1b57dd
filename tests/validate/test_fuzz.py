"""Fuzzing ``animtool.validate`` and the loader together: random bytes and random JSON edits of
the corpus rig never crash either, and a file the loader refuses always has a validation error.
"""

from __future__ import annotations

import copy
from typing import Any

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from validate.corpus import (
    codes,
    errors,
    glb_bytes,
    make_rig,
    show,
)

from animtool.errors import AnimtoolError
from animtool.io import load_bytes
from animtool.validate import (
    validate_bytes,
)


# ---------------------------------------------------------------------------- fuzzing
def _fuzz_seed() -> bytes:
    rig = make_rig()
    return rig.glb()


SEED_GLB = _fuzz_seed()
SEED_GLTF = make_rig().gltf_embedded()
_JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-3, 1 << 33) | st.floats(allow_nan=False)
    | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner,
                                                                  max_size=3),
    max_leaves=6)


def _json_paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _json_paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _json_paths(v, (*prefix, i))
    return out


SEED_DOC = make_rig().doc
SEED_PATHS = _json_paths(SEED_DOC)[1:]


def _check_outcome(data: bytes) -> None:
    """validate never raises and never reports an internal error; the loader gives an Asset
    or raises AnimtoolError, nothing else, whatever validate says (the rule for every
    command); whenever the loader refuses a file, validate reports an error."""
    issues = validate_bytes(data)
    assert "INTERNAL_ERROR" not in codes(issues), show(issues)
    try:
        load_bytes(data)
    except AnimtoolError:
        assert errors(issues), "loader refused the file, validate found no error"
    except Exception as exc:
        raise AssertionError(f"loader crashed on the file ({type(exc).__name__}: {exc}); it "
                             "may only raise AnimtoolError") from exc


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_bytes(data: st.DataObject):
    seed = data.draw(st.sampled_from([SEED_GLB, SEED_GLTF]))
    kind = data.draw(st.sampled_from(["truncate", "flip", "splice"]))
    buf = bytearray(seed)
    if kind == "truncate":
        buf = buf[:data.draw(st.integers(0, len(buf)))]
    elif kind == "flip":
        for _ in range(data.draw(st.integers(1, 8))):
            i = data.draw(st.integers(0, len(buf) - 1))
            buf[i] = data.draw(st.integers(0, 255))
    else:
        i = data.draw(st.integers(0, len(buf)))
        buf[i:i] = data.draw(st.binary(max_size=16))
    _check_outcome(bytes(buf))


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_json_edits(data: st.DataObject):
    doc = copy.deepcopy(SEED_DOC)
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(SEED_PATHS))
        parent: Any = doc
        try:
            for p in path[:-1]:
                parent = parent[p]
            action = data.draw(st.sampled_from(["replace", "delete", "number"]))
            if action == "delete":
                del parent[path[-1]]
            elif action == "number":
                parent[path[-1]] = data.draw(st.sampled_from(
                    [-1, 0, 1, 2, 3, 7, 255, 1 << 31, 2 ** 64, 0.5, -0.0, 1e300, True]))
            else:
                parent[path[-1]] = data.draw(_JSON_VALUES)
        except (KeyError, IndexError, TypeError):
            continue
    _check_outcome(glb_bytes(doc, bytes(make_rig().padded())))


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          phases=[Phase.generate])
@given(st.data())
def test_fuzz_loader_only_raises_animtool_errors(data: st.DataObject):
    doc = copy.deepcopy(SEED_DOC)
    path = data.draw(st.sampled_from(SEED_PATHS))
    parent: Any = doc
    for p in path[:-1]:
        parent = parent[p]
    parent[path[-1]] = data.draw(_JSON_VALUES)
    _check_outcome(glb_bytes(doc, bytes(make_rig().padded())))
