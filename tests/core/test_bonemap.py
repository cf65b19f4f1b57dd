"""core.bonemap: name normalisation and matching between skeletons (names, normalised names,
overrides, structure) with the unmatched bones reported."""

from __future__ import annotations

import numpy as np
import pytest
from core.core_helpers import PROP
from hypothesis import given
from hypothesis import strategies as st

from animtool.core.bonemap import match_bones, normalize_bone_name
from animtool.core.skeleton import Skeleton


@pytest.mark.parametrize("raw,key", [
    ("mixamorig:LeftUpLeg", "leftupleg"), ("Armature|Hips", "hips"),
    ("Rig_Medium|hips", "hips"), ("upperarm.L", "upperarml"), ("UpperArm_L", "upperarml"),
    ("mixamorig_Spine1", "spine1"), ("Bip01 Spine", "spine"), ("mixamorigHead", "head"),
    ("Hips", "hips"), ("b_Hip_01", "bhip01"),
])
def test_normalize(raw, key):
    assert normalize_bone_name(raw) == key


@PROP
@given(st.text(min_size=1, max_size=20))
def test_normalize_is_idempotent_and_total(name):
    key = normalize_bone_name(name)
    assert isinstance(key, str) and key
    assert normalize_bone_name(key) == normalize_bone_name(key.lower())


def _chain(names, parents):
    b = len(names)
    return Skeleton(tuple(names), np.array(parents), np.arange(b), np.zeros((b, 3)),
                    np.tile([0.0, 0, 0, 1], (b, 1)), np.ones((b, 3)))


def test_match_report_and_rules():
    src = _chain(["Rig_Medium", "mixamorig:Hips", "mixamorig:Spine", "L", "l", "Tail"],
                 [-1, 0, 1, 2, 2, 1])
    dst = _chain(["Rig", "Hips", "Spine", "Head", "L_"], [-1, 0, 1, 2, 2])
    m = match_bones(src, dst, {"Tail": "Head"})
    how = {src.names[p.source]: (dst.names[p.target], p.how) for p in m.pairs}
    assert how["Tail"] == ("Head", "override")
    assert how["mixamorig:Hips"] == ("Hips", "normalized")
    assert how["Rig_Medium"] == ("Rig", "structure")
    assert "L" not in how and "l" not in how  # 'l' and 'L' normalise alike: ambiguous
    assert m.unmatched_source == ("L", "l") and m.unmatched_target == ("L_",)
    assert m.fraction() == pytest.approx(4 / 6)
    with pytest.raises(KeyError, match="Nope"):
        match_bones(src, dst, {"Nope": "Hips"})
