"""Bone name matching between two skeletons: normalised names, user overrides, structure.

:func:`normalize_bone_name` folds the spellings exporters use for one bone: case, separators
(``_ - . space``) and namespace prefixes (``mixamorig:Hips``, ``Armature|Hips``,
``Rig_Medium|hips``, ``mixamorig_Hips``, ``Bip01 Spine``) all become ``hips`` / ``spine``.

:func:`match_bones` pairs the bones of a source skeleton with a target's, in this order:

1. ``overrides`` (source name -> target name), as given;
2. identical names;
3. identical normalised names (a normalised name shared by two bones of one skeleton is
   ambiguous and not matched this way);
4. structure: the unmatched parents of a matched pair are paired when both are unmatched
   (the rig's top node is often named for the file: ``Rig`` / ``Rig_Medium``), up the chain.

The result (:class:`BoneMatch`) lists the pairs with how each was made and the unmatched bones
of either side, for reports and for the retargeting helpers that reuse this module.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

from animtool.core.skeleton import Skeleton

# namespace prefixes exporters put before bone names when glued with a separator (not ':'/'|',
# which always end a namespace)
COMMON_PREFIXES = ("mixamorig", "armature", "bip01", "bip001", "biped", "def", "rig")
_SEPARATORS = re.compile(r"[\s_\-.]+")


def normalize_bone_name(name: str) -> str:
    """The comparison key of a bone name: no namespace, lower case, no separators.

    ``"mixamorig:LeftUpLeg"`` -> ``"leftupleg"``; ``"Armature|Hips"`` -> ``"hips"``;
    ``"upperarm.L"`` -> ``"upperarml"``; ``"mixamorig_Spine1"`` -> ``"spine1"``.
    """
    text = re.split(r"[:|]", name)[-1] if re.search(r"[:|].", name) else name
    words = [w for w in _SEPARATORS.split(text.strip()) if w]
    while len(words) > 1 and words[0].lower() in COMMON_PREFIXES:
        words = words[1:]
    out = "".join(words).lower()
    for prefix in ("mixamorig",):  # glued without a separator: "mixamorigHips"
        if out.startswith(prefix) and len(out) > len(prefix):
            out = out[len(prefix):]
    return out or name.lower()


@dataclass(frozen=True)
class BonePair:
    """One matched bone: indices in the source and target skeletons and how it was matched
    (``override``, ``name``, ``normalized`` or ``structure``)."""

    source: int
    target: int
    how: str


@dataclass(frozen=True)
class BoneMatch:
    """The bones of a source skeleton paired with a target's.

    Attributes:
        pairs: the matched bones, in source bone order.
        unmatched_source: source bone names without a match, in bone order.
        unmatched_target: target bone names without a match, in bone order.
        source_names, target_names: the two skeletons' bone names.
    """

    pairs: tuple[BonePair, ...]
    unmatched_source: tuple[str, ...]
    unmatched_target: tuple[str, ...]
    source_names: tuple[str, ...]
    target_names: tuple[str, ...]

    @property
    def source_to_target(self) -> dict[int, int]:
        return {p.source: p.target for p in self.pairs}

    @property
    def names(self) -> dict[str, str]:
        """Matched source name -> target name."""
        return {self.source_names[p.source]: self.target_names[p.target] for p in self.pairs}

    def fraction(self, source_bones: set[int] | None = None) -> float:
        """Share of ``source_bones`` (all source bones when ``None``) that are matched."""
        bones = set(range(len(self.source_names))) if source_bones is None else source_bones
        if not bones:
            return 1.0
        matched = set(self.source_to_target)
        return len(bones & matched) / len(bones)

    def as_dict(self) -> dict[str, object]:
        return {
            "matched": [{"source": self.source_names[p.source],
                         "target": self.target_names[p.target], "how": p.how}
                        for p in self.pairs],
            "unmatched_source": list(self.unmatched_source),
            "unmatched_target": list(self.unmatched_target),
        }


def _unique_keys(names: tuple[str, ...]) -> dict[str, int]:
    keys: dict[str, list[int]] = {}
    for i, n in enumerate(names):
        keys.setdefault(normalize_bone_name(n), []).append(i)
    return {k: v[0] for k, v in keys.items() if len(v) == 1}


def match_bones(source: Skeleton, target: Skeleton,
                overrides: Mapping[str, str] | None = None) -> BoneMatch:
    """Pair ``source``'s bones with ``target``'s (see the module docstring for the rules).

    ``overrides`` maps source bone names to target bone names; a name that neither skeleton
    has raises ``KeyError`` naming it. A target bone is matched at most once.
    """
    pairs: dict[int, BonePair] = {}
    taken: set[int] = set()

    def add(s: int, t: int, how: str) -> None:
        if s not in pairs and t not in taken:
            pairs[s] = BonePair(s, t, how)
            taken.add(t)

    for s_name, t_name in (overrides or {}).items():
        s = source.get(s_name)
        t = target.get(t_name)
        if s is None:
            raise KeyError(f"map: no source bone named {s_name!r}")
        if t is None:
            raise KeyError(f"map: no target bone named {t_name!r}")
        add(s, t, "override")
    for s, name in enumerate(source.names):
        t = target.get(name)
        if t is not None:
            add(s, t, "name")
    target_keys = _unique_keys(target.names)
    for key, s in _unique_keys(source.names).items():
        t = target_keys.get(key)
        if t is not None:
            add(s, t, "normalized")
    # structure: walk up from each matched pair while both parents are unmatched
    for pair in sorted(pairs.values(), key=lambda p: p.source):
        s, t = pair.source, pair.target
        while True:
            ps, pt = int(source.parents[s]), int(target.parents[t])
            if ps < 0 or pt < 0 or ps in pairs or pt in taken:
                break
            add(ps, pt, "structure")
            s, t = ps, pt
    ordered = tuple(pairs[s] for s in sorted(pairs))
    return BoneMatch(
        pairs=ordered,
        unmatched_source=tuple(n for i, n in enumerate(source.names) if i not in pairs),
        unmatched_target=tuple(n for i, n in enumerate(target.names) if i not in taken),
        source_names=source.names, target_names=target.names)
