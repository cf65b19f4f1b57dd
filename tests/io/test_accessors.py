"""AccessorReader and encode() against documents built in code (glTF 2.0 spec section 3.6)."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from animtool import InputError
from animtool.io.accessors import (
    BYTE,
    FLOAT,
    MAX_ACCESSOR_COUNT,
    SHORT,
    UNSIGNED_BYTE,
    UNSIGNED_INT,
    UNSIGNED_SHORT,
    AccessorReader,
    element_layout,
    encode,
)

COMPONENTS = [BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT]
NAMES = {BYTE: "BYTE", UNSIGNED_BYTE: "UBYTE", SHORT: "SHORT", UNSIGNED_SHORT: "USHORT",
         UNSIGNED_INT: "UINT", FLOAT: "FLOAT"}
TYPES = ["SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4"]
NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
DTYPES = {BYTE: np.dtype("<i1"), UNSIGNED_BYTE: np.dtype("<u1"), SHORT: np.dtype("<i2"),
          UNSIGNED_SHORT: np.dtype("<u2"), UNSIGNED_INT: np.dtype("<u4"), FLOAT: np.dtype("<f4")}
NORMALIZABLE = [BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT]


def spec_normalized(c: int, component_type: int) -> float:
    """glTF 2.0 spec 3.11 'Animations' / 3.6.2.2 equations, one component at a time."""
    if component_type == BYTE:
        return max(c / 127.0, -1.0)
    if component_type == UNSIGNED_BYTE:
        return c / 255.0
    if component_type == SHORT:
        return max(c / 32767.0, -1.0)
    if component_type == UNSIGNED_SHORT:
        return c / 65535.0
    raise AssertionError(component_type)


def sample_values(component_type: int, type_: str, count: int = 5, seed: int = 0) -> np.ndarray:
    """``(count, components)`` values of the component dtype, type extremes in the first rows."""
    rng = np.random.default_rng(seed)
    n = NCOMP[type_]
    dtype = DTYPES[component_type]
    if component_type == FLOAT:
        vals = rng.normal(scale=1e3, size=(count, n)).astype(dtype)
        special = np.array([-0.0, np.finfo(np.float32).tiny / 4, np.finfo(np.float32).max,
                            -np.inf, 1.0, np.finfo(np.float32).min], dtype=dtype)
    else:
        info = np.iinfo(dtype)
        vals = rng.integers(info.min, int(info.max) + 1, size=(count, n)).astype(dtype)
        special = np.array([info.min, info.max, 0, 1, info.max - 1, info.min + 1], dtype=dtype)
    flat = vals.reshape(-1)
    flat[: min(len(special), flat.size)] = special[: flat.size]
    return flat.reshape(count, n)


def reader_of(builder: Any, doc: dict[str, Any] | None = None) -> AccessorReader:
    return AccessorReader(doc if doc is not None else builder.document(), [builder.buffer()])


def assert_same_raw(got: np.ndarray, want: np.ndarray) -> None:
    assert got.dtype == want.dtype, (got.dtype, want.dtype)
    assert got.shape == want.shape, (got.shape, want.shape)
    assert got.tobytes() == want.tobytes()


def expect_input_error(fn: Any, pointer: str, match: str) -> InputError:
    with pytest.raises(InputError, match=match) as info:
        fn()
    assert info.value.pointer == pointer, str(info.value)
    return info.value


# ---------------------------------------------------------------------------- layouts
@pytest.mark.parametrize(
    ("component_type", "type_", "size"),
    [
        (BYTE, "VEC3", 3), (FLOAT, "VEC3", 12), (SHORT, "VEC2", 4),
        (BYTE, "MAT2", 8),  # two 2-byte columns, each padded to 4
        (UNSIGNED_BYTE, "MAT3", 12),  # three 3-byte columns, each padded to 4
        (SHORT, "MAT3", 24),  # three 6-byte columns, each padded to 8
        (UNSIGNED_SHORT, "MAT2", 8), (BYTE, "MAT4", 16), (SHORT, "MAT4", 32),
        (FLOAT, "MAT3", 36), (FLOAT, "MAT4", 64),
    ],
)
def test_element_size_follows_the_spec(tools, component_type, type_, size):
    assert element_layout(component_type, type_).element_size == size
    assert tools.spec_layout(component_type, type_)[2] == size


# ---------------------------------------------------------------------------- every type
@pytest.mark.parametrize(
    ("component_type", "type_"),
    list(itertools.product(COMPONENTS, TYPES)),
    ids=[f"{NAMES[c]}-{t}" for c, t in itertools.product(COMPONENTS, TYPES)],
)
def test_decode_every_component_type_and_type(gltf_builder, component_type, type_):
    values = sample_values(component_type, type_)
    b = gltf_builder()
    b.add_accessor(np.zeros((1, 1), dtype=np.float32), FLOAT, "SCALAR")  # something before it
    index = b.add_accessor(values, component_type, type_, lead=4)
    reader = reader_of(b)
    assert_same_raw(reader.read_raw(index), values)
    decoded = reader.read(index)
    assert decoded.dtype == np.float64
    assert np.array_equal(decoded, values.astype(np.float64))
    assert reader.header(index) == (component_type, type_, len(values), False)


@pytest.mark.parametrize(
    ("type_", "component_type", "stored", "want"),
    [
        # MAT2 of BYTE: | m00 m10 -- -- | m01 m11 -- -- |
        ("MAT2", BYTE, bytes([1, 2, 0xCD, 0xCD, 3, 0xFF, 0xCD, 0xCD]), [1, 2, 3, -1]),
        # MAT3 of UNSIGNED_BYTE: three 3-byte columns, one padding byte each
        ("MAT3", UNSIGNED_BYTE,
         bytes([1, 2, 3, 0xCD, 4, 5, 6, 0xCD, 7, 8, 9, 0xCD]), [1, 2, 3, 4, 5, 6, 7, 8, 9]),
        # MAT3 of SHORT: three 6-byte columns at bytes 0, 8, 16, two padding bytes each
        ("MAT3", SHORT,
         b"".join(np.array(col, "<i2").tobytes() + b"\xcd\xcd"
                  for col in ([1, 2, 3], [4, 5, 6], [7, 8, -9])),
         [1, 2, 3, 4, 5, 6, 7, 8, -9]),
        # MAT2 of SHORT and MAT4 of BYTE need no padding
        ("MAT2", SHORT, np.array([1, -2, 3, -4], "<i2").tobytes(), [1, -2, 3, -4]),
        ("MAT4", BYTE, bytes(range(16)), list(range(16))),
    ],
)
def test_matrix_column_padding_byte_for_byte(gltf_builder, type_, component_type, stored, want):
    """Hand-written bytes from the spec's alignment diagrams (padding filled with 0xCD)."""
    assert len(stored) == element_layout(component_type, type_).element_size
    b = gltf_builder()
    view = b.add_view(stored * 2)  # two elements
    b.add_raw_accessor({"bufferView": view, "componentType": component_type, "count": 2,
                        "type": type_})
    raw = reader_of(b).read_raw(0)
    want_arr = np.array([want, want], dtype=DTYPES[component_type])
    assert_same_raw(raw, want_arr)


def test_read_matrices_transposes_column_major_storage(gltf_builder):
    m = np.arange(16, dtype=np.float64).reshape(4, 4)  # row-major, m[r, c]
    b = gltf_builder()
    b.add_accessor(m.T.reshape(1, 16), FLOAT, "MAT4")  # column-major in the file
    assert np.array_equal(reader_of(b).read_matrices(0), m[None])


# ---------------------------------------------------------------------------- normalized
@pytest.mark.parametrize("type_", ["SCALAR", "VEC2", "VEC3", "VEC4", "MAT2"])
@pytest.mark.parametrize("component_type", NORMALIZABLE, ids=[NAMES[c] for c in NORMALIZABLE])
def test_normalized_integers_decode_by_the_spec_equations(gltf_builder, component_type, type_):
    values = sample_values(component_type, type_, count=7, seed=3)
    b = gltf_builder()
    index = b.add_accessor(values, component_type, type_, normalized=True)
    decoded = reader_of(b).read(index)
    want = np.array([[spec_normalized(int(c), component_type) for c in row] for row in values])
    assert decoded.dtype == np.float64
    assert np.array_equal(decoded, want)
    assert_same_raw(reader_of(b).read_raw(index), values)  # raw stays raw


@pytest.mark.parametrize(
    ("component_type", "stored", "want"),
    [
        (BYTE, [-128, -127, -1, 0, 1, 127],
         [-1.0, -1.0, -1 / 127.0, 0.0, 1 / 127.0, 1.0]),
        (UNSIGNED_BYTE, [0, 1, 128, 255], [0.0, 1 / 255.0, 128 / 255.0, 1.0]),
        (SHORT, [-32768, -32767, -1, 0, 16384, 32767],
         [-1.0, -1.0, -1 / 32767.0, 0.0, 16384 / 32767.0, 1.0]),
        (UNSIGNED_SHORT, [0, 1, 65535], [0.0, 1 / 65535.0, 1.0]),
    ],
)
def test_normalized_extremes(gltf_builder, component_type, stored, want):
    b = gltf_builder()
    b.add_accessor(np.array(stored), component_type, "SCALAR", normalized=True)
    got = reader_of(b).read(0)[:, 0]
    assert np.array_equal(got, np.array(want))
    assert got.min() >= -1.0 and got.max() <= 1.0


# ---------------------------------------------------------------------------- layout in views
def test_interleaved_byte_stride(gltf_builder):
    """POSITION (VEC3 FLOAT), TEXCOORD (VEC2 USHORT normalized), COLOR (VEC4 UBYTE normalized)
    interleaved in one view of stride 20."""
    n = 4
    rec = np.zeros(n, dtype=[("p", "<f4", 3), ("uv", "<u2", 2), ("c", "<u1", 4)])
    assert rec.dtype.itemsize == 20
    rng = np.random.default_rng(7)
    rec["p"] = rng.normal(size=(n, 3))
    rec["uv"] = rng.integers(0, 65536, size=(n, 2))
    rec["c"] = rng.integers(0, 256, size=(n, 4))
    b = gltf_builder()
    view = b.add_view(rec.tobytes(), byte_stride=20, lead=8, target=34962)
    b.add_raw_accessor({"bufferView": view, "componentType": FLOAT, "count": n, "type": "VEC3"})
    b.add_raw_accessor({"bufferView": view, "byteOffset": 12, "componentType": UNSIGNED_SHORT,
                        "normalized": True, "count": n, "type": "VEC2"})
    b.add_raw_accessor({"bufferView": view, "byteOffset": 16, "componentType": UNSIGNED_BYTE,
                        "normalized": True, "count": n, "type": "VEC4"})
    r = reader_of(b)
    assert_same_raw(r.read_raw(0), rec["p"])
    assert np.array_equal(r.read(1), rec["uv"] / 65535.0)
    assert np.array_equal(r.read(2), rec["c"] / 255.0)
    assert_same_raw(r.read_raw(2), rec["c"])


@pytest.mark.parametrize(("type_", "component_type"), [("MAT3", BYTE), ("MAT2", SHORT),
                                                        ("VEC3", UNSIGNED_SHORT)])
def test_byte_stride_larger_than_padded_element(gltf_builder, type_, component_type):
    values = sample_values(component_type, type_, count=3, seed=1)
    b = gltf_builder()
    b.add_accessor(values, component_type, type_, byte_stride=28)
    assert_same_raw(reader_of(b).read_raw(0), values)


@pytest.mark.parametrize("component_type", COMPONENTS, ids=[NAMES[c] for c in COMPONENTS])
def test_byte_offset_on_view_and_accessor(gltf_builder, component_type):
    """The view starts 8 junk bytes in; two accessors sit at byteOffset 0 and 8 inside it."""
    a = sample_values(component_type, "VEC2", count=1, seed=2)
    c = sample_values(component_type, "VEC2", count=3, seed=5)
    data = a.tobytes().ljust(8, b"\xab") + c.tobytes()
    offset = 8
    b = gltf_builder()
    view = b.add_view(data, lead=8)
    assert b.buffer_views[view]["byteOffset"] >= 8
    b.add_raw_accessor({"bufferView": view, "componentType": component_type, "count": 1,
                        "type": "VEC2"})
    b.add_raw_accessor({"bufferView": view, "byteOffset": offset, "componentType": component_type,
                        "count": 3, "type": "VEC2"})
    r = reader_of(b)
    assert_same_raw(r.read_raw(0), a)
    assert_same_raw(r.read_raw(1), c)


def test_accessor_byte_offset_with_builder(gltf_builder):
    values = sample_values(FLOAT, "VEC4", count=3, seed=9)
    b = gltf_builder()
    index = b.add_accessor(values, FLOAT, "VEC4", byte_offset=12, lead=4)
    assert b.accessors[index]["byteOffset"] == 12
    assert_same_raw(reader_of(b).read_raw(index), values)


def test_misaligned_data_is_still_decoded(gltf_builder):
    """Invalid glTF (SHORT at an odd offset), which the reader documents it decodes anyway."""
    values = np.array([[1, -2], [300, -32768]], dtype="<i2")
    b = gltf_builder()
    b.add_accessor(values, SHORT, "VEC2", byte_offset=1)
    assert_same_raw(reader_of(b).read_raw(0), values)


# ---------------------------------------------------------------------------- no bufferView
@pytest.mark.parametrize(("component_type", "type_"),
                         [(FLOAT, "VEC3"), (SHORT, "VEC4"), (UNSIGNED_INT, "SCALAR"),
                          (BYTE, "MAT2"), (FLOAT, "MAT4")])
def test_accessor_without_buffer_view_is_zeros(gltf_builder, component_type, type_):
    b = gltf_builder()
    b.add_raw_accessor({"componentType": component_type, "count": 3, "type": type_})
    r = AccessorReader(b.document(), [])
    assert_same_raw(r.read_raw(0), np.zeros((3, NCOMP[type_]), dtype=DTYPES[component_type]))
    assert np.array_equal(r.read(0), np.zeros((3, NCOMP[type_])))


def test_normalized_accessor_without_buffer_view_is_zero_floats(gltf_builder):
    b = gltf_builder()
    b.add_raw_accessor({"componentType": SHORT, "normalized": True, "count": 2, "type": "VEC4"})
    got = AccessorReader(b.document(), []).read(0)
    assert got.dtype == np.float64 and np.array_equal(got, np.zeros((2, 4)))


# ---------------------------------------------------------------------------- sparse
def _sparse(b: Any, base: np.ndarray | None, count: int, component_type: int, type_: str,
            indices: list[int], index_type: int, values: np.ndarray,
            normalized: bool = False) -> int:
    acc: dict[str, Any] = {"componentType": component_type, "count": count, "type": type_}
    if base is not None:
        acc["bufferView"] = b.add_view(base.astype(DTYPES[component_type]).tobytes())
    if normalized:
        acc["normalized"] = True
    iview = b.add_view(bytes([0x11] * 4) + np.array(indices, DTYPES[index_type]).tobytes())
    vview = b.add_view(values.astype(DTYPES[component_type]).tobytes())
    acc["sparse"] = {
        "count": len(indices),
        "indices": {"bufferView": iview, "byteOffset": 4, "componentType": index_type},
        "values": {"bufferView": vview},
    }
    return b.add_raw_accessor(acc)


@pytest.mark.parametrize("with_view", [True, False], ids=["with-bufferView", "zeros-base"])
@pytest.mark.parametrize("index_type", [UNSIGNED_BYTE, UNSIGNED_SHORT, UNSIGNED_INT],
                         ids=["UBYTE", "USHORT", "UINT"])
def test_sparse_substitution(gltf_builder, with_view, index_type):
    base = np.arange(18, dtype=np.float32).reshape(6, 3) + 0.5
    values = np.array([[-1, -2, -3], [-4, -5, -6]], dtype=np.float32)
    b = gltf_builder()
    index = _sparse(b, base if with_view else None, 6, FLOAT, "VEC3", [1, 4], index_type, values)
    want = base.copy() if with_view else np.zeros((6, 3), np.float32)
    want[[1, 4]] = values
    assert_same_raw(reader_of(b).read_raw(index), want)


def test_sparse_normalized_values_are_normalized(gltf_builder):
    base = np.array([[0, 0, 0, 32767]] * 3, dtype="<i2")
    values = np.array([[-32768, 0, 16384, 0]], dtype="<i2")
    b = gltf_builder()
    index = _sparse(b, base, 3, SHORT, "VEC4", [2], UNSIGNED_SHORT, values, normalized=True)
    got = reader_of(b).read(index)
    assert np.array_equal(got[0], [0, 0, 0, 1.0])
    assert np.array_equal(got[2], [-1.0, 0.0, 16384 / 32767.0, 0.0])


@pytest.mark.parametrize("indices", [[4, 1], [2, 2]], ids=["decreasing", "repeated"])
def test_sparse_indices_not_increasing(gltf_builder, indices):
    b = gltf_builder()
    _sparse(b, None, 6, FLOAT, "SCALAR", indices, UNSIGNED_SHORT, np.ones(2))
    expect_input_error(lambda: reader_of(b).read_raw(0), "/accessors/0/sparse/indices",
                       "increasing")


def test_sparse_index_past_count(gltf_builder):
    b = gltf_builder()
    _sparse(b, None, 6, FLOAT, "SCALAR", [1, 6], UNSIGNED_BYTE, np.ones(2))
    expect_input_error(lambda: reader_of(b).read_raw(0), "/accessors/0/sparse/indices", "< 6")


def test_sparse_count_larger_than_count(gltf_builder):
    b = gltf_builder()
    _sparse(b, None, 2, FLOAT, "SCALAR", [0, 1, 2], UNSIGNED_BYTE, np.ones(3))
    expect_input_error(lambda: reader_of(b).read_raw(0), "/accessors/0/sparse/count",
                       "sparse count")


def test_sparse_index_component_type_must_be_unsigned(gltf_builder):
    b = gltf_builder()
    _sparse(b, None, 4, FLOAT, "SCALAR", [0, 1], UNSIGNED_BYTE, np.ones(2))
    b.accessors[0]["sparse"]["indices"]["componentType"] = BYTE
    expect_input_error(lambda: reader_of(b).read_raw(0),
                       "/accessors/0/sparse/indices/componentType", "componentType")


def test_sparse_bad_views(gltf_builder):
    b = gltf_builder()
    _sparse(b, None, 4, FLOAT, "VEC3", [0, 1], UNSIGNED_BYTE, np.ones((2, 3)))
    doc = b.document()
    doc["accessors"][0]["sparse"]["indices"]["bufferView"] = 42
    expect_input_error(lambda: reader_of(b, doc).read_raw(0),
                       "/accessors/0/sparse/indices/bufferView", "bufferView index")
    doc = b.document()
    doc["accessors"][0]["sparse"]["values"]["byteOffset"] = 4  # 24 bytes of values in 24
    expect_input_error(lambda: reader_of(b, doc).read_raw(0), "/accessors/0/sparse/values",
                       "fit in its bufferView")


# ---------------------------------------------------------------------------- bounds
def test_count_too_large_for_the_view(gltf_builder):
    b = gltf_builder()
    b.add_accessor(np.ones((4, 3), np.float32), FLOAT, "VEC3")
    doc = b.document()
    doc["accessors"][0]["count"] = 5
    err = expect_input_error(lambda: reader_of(b, doc).read_raw(0), "/accessors/0",
                             "fit in its bufferView")
    assert "48 bytes" in str(err) and "60" in str(err)


def test_exact_fit_with_stride_and_one_byte_short(gltf_builder):
    """The last element needs only its own size, not a whole stride."""
    values = np.arange(9, dtype=np.float32).reshape(3, 3)
    b = gltf_builder()
    b.add_accessor(values, FLOAT, "VEC3", byte_stride=16)
    assert b.buffer_views[0]["byteLength"] == 2 * 16 + 12
    assert_same_raw(reader_of(b).read_raw(0), values)
    doc = b.document()
    doc["bufferViews"][0]["byteLength"] -= 1
    expect_input_error(lambda: reader_of(b, doc).read_raw(0), "/accessors/0", "fit")


def test_accessor_byte_offset_past_the_view(gltf_builder):
    b = gltf_builder()
    b.add_accessor(np.ones((2, 2), np.float32), FLOAT, "VEC2")
    doc = b.document()
    doc["accessors"][0]["byteOffset"] = 4
    expect_input_error(lambda: reader_of(b, doc).read_raw(0), "/accessors/0", "byteOffset 4")


def test_view_past_the_buffer_end(gltf_builder):
    b = gltf_builder()
    b.add_accessor(np.ones((2, 2), np.float32), FLOAT, "VEC2")
    doc = b.document()
    doc["bufferViews"][0]["byteLength"] = 4096
    expect_input_error(lambda: reader_of(b, doc).read_raw(0), "/bufferViews/0", "fit in buffer")
    doc = b.document()
    doc["bufferViews"][0]["byteOffset"] = len(b.buffer()) - 8
    expect_input_error(lambda: reader_of(b, doc).read_raw(0), "/bufferViews/0", "fit in buffer")


@pytest.mark.parametrize("bad", [1, -1, "0", None, True, 1.0])
def test_bad_buffer_view_index(gltf_builder, bad):
    b = gltf_builder()
    b.add_accessor(np.ones((2, 2), np.float32), FLOAT, "VEC2")
    doc = b.document()
    doc["accessors"][0]["bufferView"] = bad
    expect_input_error(lambda: reader_of(b, doc).read_raw(0), "/accessors/0/bufferView",
                       "bufferView index")


def test_bad_buffer_index_and_missing_buffer_data(gltf_builder):
    b = gltf_builder()
    b.add_accessor(np.ones((2, 2), np.float32), FLOAT, "VEC2")
    doc = b.document()
    doc["bufferViews"][0]["buffer"] = 3
    expect_input_error(lambda: reader_of(b, doc).read_raw(0), "/bufferViews/0/buffer",
                       "buffer index")
    expect_input_error(lambda: AccessorReader(b.document(), [None]).read_raw(0), "/buffers/0",
                       "not available")


@pytest.mark.parametrize("stride", [0, 2, 6, 256, 1.5])
def test_bad_byte_stride(gltf_builder, stride):
    b = gltf_builder()
    b.add_accessor(np.ones((2, 1), np.float32), FLOAT, "SCALAR")
    doc = b.document()
    doc["bufferViews"][0]["byteStride"] = stride
    expect_input_error(lambda: reader_of(b, doc).read_raw(0), "/bufferViews/0/byteStride",
                       "byteStride")


def test_byte_stride_smaller_than_element(gltf_builder):
    b = gltf_builder()
    b.add_accessor(np.ones((2, 4), np.float32), FLOAT, "VEC4", byte_stride=20)
    doc = b.document()
    doc["bufferViews"][0]["byteStride"] = 8
    expect_input_error(lambda: reader_of(b, doc).read_raw(0), "/accessors/0", "element size 16")


@pytest.mark.parametrize(
    ("key", "value", "pointer", "match"),
    [
        ("componentType", 5124, "/accessors/0/componentType", "componentType"),
        ("componentType", None, "/accessors/0/componentType", "componentType"),
        ("type", "VEC5", "/accessors/0/type", "type"),
        ("count", 0, "/accessors/0/count", "count"),
        ("count", -3, "/accessors/0/count", "count"),
        ("count", 2.0, "/accessors/0/count", "count"),
        ("count", True, "/accessors/0/count", "count"),
        ("count", MAX_ACCESSOR_COUNT + 1, "/accessors/0/count", "count"),
        ("byteOffset", -4, "/accessors/0/byteOffset", "byteOffset"),
    ],
)
def test_bad_accessor_fields(gltf_builder, key, value, pointer, match):
    b = gltf_builder()
    b.add_accessor(np.ones((2, 1), np.float32), FLOAT, "SCALAR")
    doc = b.document()
    doc["accessors"][0][key] = value
    expect_input_error(lambda: reader_of(b, doc).read_raw(0), pointer, match)


def test_missing_count_and_zero_view_length(gltf_builder):
    b = gltf_builder()
    b.add_accessor(np.ones((2, 1), np.float32), FLOAT, "SCALAR")
    doc = b.document()
    del doc["accessors"][0]["count"]
    expect_input_error(lambda: reader_of(b, doc).read_raw(0), "/accessors/0", "count")
    doc = b.document()
    doc["bufferViews"][0]["byteLength"] = 0
    expect_input_error(lambda: reader_of(b, doc).read_raw(0), "/bufferViews/0/byteLength",
                       "byteLength")


def test_check_index(gltf_builder):
    b = gltf_builder()
    b.add_accessor(np.ones((2, 1), np.float32), FLOAT, "SCALAR")
    r = reader_of(b)
    assert r.check_index(0, "/x") == 0
    expect_input_error(lambda: r.check_index(99, "/animations/0/samplers/0/input"),
                       "/animations/0/samplers/0/input", "accessor index in 0..0, got 99")
    empty = AccessorReader({"asset": {"version": "2.0"}}, [])
    expect_input_error(lambda: empty.check_index(0, "/skins/0/inverseBindMatrices"),
                       "/skins/0/inverseBindMatrices", "no accessors")


# ---------------------------------------------------------------------------- encoding
def _decode_encoded(gltf_builder: Any, data: bytes, component_type: int, type_: str, count: int,
                    normalized: bool, lo: list[Any], hi: list[Any]) -> AccessorReader:
    b = gltf_builder()
    view = b.add_view(data)
    acc = {"bufferView": view, "componentType": component_type, "count": count, "type": type_,
           "min": lo, "max": hi}
    if normalized:
        acc["normalized"] = True
    b.add_raw_accessor(acc)
    return reader_of(b)


def test_encode_float_round_trip_with_min_max(gltf_builder):
    values = np.array([[0.1, -2.5, 3.0], [1e-8, 7.25, -3.0], [-0.0, 1e30, 0.5]])
    data, lo, hi = encode(values, FLOAT, False)
    f32 = values.astype(np.float32)
    assert data == f32.tobytes()
    assert lo == [float(v) for v in f32.min(axis=0)]
    assert hi == [float(v) for v in f32.max(axis=0)]
    assert all(isinstance(v, float) for v in lo + hi)
    r = _decode_encoded(gltf_builder, data, FLOAT, "VEC3", 3, False, lo, hi)
    assert np.array_equal(r.read(0), f32.astype(np.float64))


@pytest.mark.parametrize(("component_type", "div"), [(SHORT, 32767.0), (BYTE, 127.0)])
def test_encode_normalized_round_trip(gltf_builder, component_type, div):
    rng = np.random.default_rng(11)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[0] = [0, 0, 0, 1]
    q[1] = [-1, 0, 0, 0]
    data, lo, hi = encode(q, component_type, True)
    stored = np.frombuffer(data, DTYPES[component_type]).reshape(50, 4)
    assert lo == [int(v) for v in stored.min(axis=0)] and hi == [int(v) for v in
                                                                  stored.max(axis=0)]
    assert all(isinstance(v, int) for v in lo + hi)  # min/max of the stored integers
    assert int(stored.min()) >= -div  # never the -128 / -32768 code
    r = _decode_encoded(gltf_builder, data, component_type, "VEC4", 50, True, lo, hi)
    decoded = r.read(0)
    assert np.all(np.abs(decoded - q) <= 0.5 / div + 1e-12)
    assert np.array_equal(decoded[0], [0, 0, 0, 1.0]) and np.array_equal(decoded[1],
                                                                          [-1.0, 0, 0, 0])


def test_encode_normalized_rounding_and_range():
    data, lo, hi = encode(np.array([[-1.0], [1.0], [0.5], [-0.25], [1.5], [-2.0]]), SHORT, True)
    stored = np.frombuffer(data, "<i2").tolist()
    # 0.5 * 32767 = 16383.5 rounds half to even; out-of-range values clip to the type's range
    assert stored == [-32767, 32767, 16384, -8192, 32767, -32767]
    assert lo == [-32767] and hi == [32767]
    data, lo, hi = encode(np.array([[0.0, 1.0], [0.5, 0.2]]), UNSIGNED_BYTE, True)
    assert np.frombuffer(data, "<u1").tolist() == [0, 255, 128, 51]
    assert lo == [0, 51] and hi == [128, 255]


# matrices whose tight packing equals the spec layout (encode() knows nothing of padding)
_TIGHT = [(c, t) for c, t in itertools.product(COMPONENTS, TYPES)
          if element_layout(c, t).element_size == DTYPES[c].itemsize * NCOMP[t]]


@st.composite
def _arrays(draw: Any) -> tuple[int, str, np.ndarray]:
    component_type, type_ = draw(st.sampled_from(_TIGHT))
    count = draw(st.integers(1, 12))
    dtype = DTYPES[component_type]
    if component_type == FLOAT:
        elements = st.floats(width=32, allow_nan=False)
    else:
        info = np.iinfo(dtype)
        elements = st.integers(int(info.min), int(info.max))
    arr = draw(hnp.arrays(dtype, (count, NCOMP[type_]), elements=elements))
    return component_type, type_, arr


@settings(max_examples=300, deadline=None)
@given(_arrays())
def test_property_encode_decode_identical(gltf_builder, case):
    component_type, type_, arr = case
    data, lo, hi = encode(arr, component_type, False)
    assert data == arr.tobytes()
    assert np.array_equal(np.asarray(lo), arr.min(axis=0))
    assert np.array_equal(np.asarray(hi), arr.max(axis=0))
    r = _decode_encoded(gltf_builder, data, component_type, type_, len(arr), False, lo, hi)
    assert_same_raw(r.read_raw(0), arr)
    assert np.array_equal(r.read(0), arr.astype(np.float64))


@st.composite
def _normalized_ints(draw: Any) -> tuple[int, np.ndarray]:
    component_type = draw(st.sampled_from(NORMALIZABLE))
    info = np.iinfo(DTYPES[component_type])
    arr = draw(hnp.arrays(DTYPES[component_type], (draw(st.integers(1, 10)), 4),
                          elements=st.integers(int(info.min), int(info.max))))
    return component_type, arr


@settings(max_examples=300, deadline=None)
@given(_normalized_ints())
def test_property_normalized_decode_encode_is_stable(gltf_builder, case):
    """decode -> encode gives back the stored integers (the signed minimum becomes min + 1,
    which decodes to the same -1.0)."""
    component_type, arr = case
    b = gltf_builder()
    b.add_accessor(arr, component_type, "VEC4", normalized=True)
    decoded = reader_of(b).read(0)
    data, _, _ = encode(decoded, component_type, True)
    again = np.frombuffer(data, DTYPES[component_type]).reshape(arr.shape)
    want = arr.copy()
    if component_type in (BYTE, SHORT):
        info = np.iinfo(DTYPES[component_type])
        want[want == info.min] = info.min + 1
    assert_same_raw(again, want)
    b2 = gltf_builder()
    b2.add_accessor(again, component_type, "VEC4", normalized=True)
    assert np.array_equal(reader_of(b2).read(0), decoded)
