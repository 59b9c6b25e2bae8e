"""Which of a character's bones are the humanoid's hips, spine, chest, neck, head and limbs.

The 19-joint humanoid every imported rig gets (MakeHuman's coarse rig, ``rigs/makehuman``):
hips → spine → chest → neck → head; chest → clavicle → upperarm → lowerarm → hand; hips →
upperleg → lowerleg → foot, ``.L``/``.R``. :func:`map_bones` finds each from the bone *names* of
the common conventions, after stripping namespaces and prefixes and finding the side:

======================  ==========================================================================
Mixamo                  ``mixamorig:Hips``, ``LeftShoulder``, ``LeftArm``, ``LeftForeArm``, ``LeftUpLeg``, ``LeftLeg``
Unity / VRM humanoid    ``LeftUpperArm``, ``LeftLowerLeg``, ``UpperChest``; ``J_Bip_L_UpperArm``
Character Creator       ``CC_Base_Hip``, ``CC_Base_L_Upperarm``, ``CC_Base_L_Forearm``, ``CC_Base_L_Calf``
Rigify / metarig        ``spine``, ``spine.003``, ``shoulder.L``, ``upper_arm.L``, ``forearm.L``, ``thigh.L``, ``shin.L``
MakeHuman               ``upperarm01.L``, ``lowerarm01.L``, ``wrist.L``, ``upperleg01.L``, ``lowerleg01.L``
Quaternius / generic    ``UpperArm.L``, ``LowerArm.L``, ``Wrist.L``, ``UpperLeg.L``, ``Abdomen``, ``Torso``
numbered chains         ``arm_joint_L_1..3``, ``leg_joint_L_1..3`` (Khronos' RiggedFigure / CesiumMan)
======================  ==========================================================================

The *structure* then decides what names cannot: the hips are the lowest common ancestor of both
thighs and the head; the chest is the spine bone nearest 45 % of the way from the hips to the
neck (where NiTE's TORSO point sits), the spine the first bone above the hips. Twist, roll, IK,
pole and end bones never anchor a joint. Every bone not chosen follows its nearest chosen
ancestor (its weights go there). ``overrides`` (rig joint → bone name) win over all of it.
"""

from __future__ import annotations

import re

import numpy as np

__all__ = ["RIG_JOINTS", "RIG_PARENT", "map_bones", "classify"]

SIDES = ("L", "R")
LIMB = ("clavicle", "upperarm", "lowerarm", "hand", "upperleg", "lowerleg", "foot")
RIG_JOINTS: tuple[str, ...] = ("hips", "spine", "chest", "neck", "head") + tuple(
    f"{r}.{s}" for s in SIDES for r in LIMB)
RIG_PARENT: dict[str, str | None] = {"hips": None, "spine": "hips", "chest": "spine", "neck": "chest", "head": "neck"}
for _s in SIDES:
    RIG_PARENT.update({f"clavicle.{_s}": "chest", f"upperarm.{_s}": f"clavicle.{_s}",
                       f"lowerarm.{_s}": f"upperarm.{_s}", f"hand.{_s}": f"lowerarm.{_s}",
                       f"upperleg.{_s}": "hips", f"lowerleg.{_s}": f"upperleg.{_s}",
                       f"foot.{_s}": f"lowerleg.{_s}"})
OPTIONAL = {"spine", "neck", "clavicle.L", "clavicle.R"}

# core word (side, separators and digits removed, lower case) -> role
_ROLE = {
    "hips": "hips", "hip": "hips", "pelvis": "hips", "root": "root",
    "spine": "spine", "abdomen": "spine", "waist": "spine", "torso": "spine", "chest": "spine",
    "upperchest": "spine", "belly": "spine", "stomach": "spine", "ribcage": "spine",
    "neck": "neck", "head": "head",
    "clavicle": "clavicle", "shoulder": "clavicle", "collar": "clavicle", "collarbone": "clavicle",
    "upperarm": "upperarm", "arm": "upperarm", "uparm": "upperarm", "humerus": "upperarm",
    "forearm": "lowerarm", "lowerarm": "lowerarm", "elbow": "lowerarm", "loarm": "lowerarm",
    "hand": "hand", "wrist": "hand", "palm": "hand",
    "upperleg": "upperleg", "upleg": "upperleg", "thigh": "upperleg", "femur": "upperleg",
    "lowerleg": "lowerleg", "leg": "lowerleg", "shin": "lowerleg", "calf": "lowerleg", "knee": "lowerleg",
    "foot": "foot", "ankle": "foot",
}
_NUMBERED = {"armjoint": ("upperarm", "lowerarm", "hand"), "legjoint": ("upperleg", "lowerleg", "foot"),
             "arm": ("upperarm", "lowerarm", "hand"), "leg": ("upperleg", "lowerleg", "foot")}
_SKIP = re.compile(r"twist|roll|ik|pole|target|end|nub|ctrl|control|helper|ref|share|null|socket|tip|^pt$")
_PREFIX = re.compile(r"^(mixamorig\d*|cc_base|def|org|mch|j_bip|bip0*1|b|bn|bone|jnt|sk|ue)(?=[^a-z]|$)[_\-. ]*")


def classify(name: str) -> tuple[str | None, str | None, str, int | None]:
    """(role, side 'L'/'R'/None, core word, trailing number) of a bone name."""
    n = name.split(":")[-1].split("|")[-1]
    n = re.sub(r"(?<=[a-z])(?=[A-Z])", "_", n).lower()            # LeftUpLeg -> left_up_leg
    while True:
        m = _PREFIX.match(n)
        if not m or not m.group(0):
            break
        n = n[m.end():]
    side = None
    tokens = [t for t in re.split(r"[_\-. ]+", n) if t]
    kept = []
    for t in tokens:
        if t in ("l", "left") and side is None:
            side = "L"
        elif t in ("r", "right") and side is None:
            side = "R"
        elif t in ("c", "m", "mid", "center", "centre"):
            continue
        else:
            kept.append(t)
    number = None
    if kept and kept[-1].isdigit():
        number = int(kept[-1])
    core = re.sub(r"\d+", "", "".join(kept))
    if _SKIP.search(core):
        return None, side, core, number
    role = _ROLE.get(core)
    if role is None:              # torso_joint_2, neck_joint_1: a trunk word before 'joint'/'bone'
        trunk = _ROLE.get(re.sub(r"(joint|bone|jnt)$", "", core))
        role = trunk if trunk in ("hips", "spine", "neck", "head") else None
    return role, side, core, number


def _ancestors(i: int, parents) -> list[int]:
    out = []
    while i >= 0:
        out.append(i)
        i = int(parents[i])
    return out


def map_bones(names: list[str], parents: np.ndarray, heads: np.ndarray, up: np.ndarray,
              left: np.ndarray | None = None, overrides: dict[str, str] | None = None,
              carries_weight: np.ndarray | None = None) -> tuple[dict[str, int], list[str]]:
    """Rig joint → bone index for the humanoid's 19 joints (optional ones may be missing), and a
    list of what is missing (empty when the skeleton is a usable humanoid).

    ``heads`` (B,3) bind positions, ``up`` the character's up; ``left`` (optional) its left, used
    to give a bone without a side in its name the side it lies on."""
    overrides = dict(overrides or {})
    parents = np.asarray(parents)
    h = heads @ up
    by_role: dict[tuple[str, str | None], list[int]] = {}
    numbered: dict[tuple[str, str | None], list[tuple[int, int]]] = {}
    for i, nm in enumerate(names):
        role, side, core, num = classify(nm)
        if side is None and left is not None and role in ("clavicle", "upperarm", "lowerarm", "hand",
                                                          "upperleg", "lowerleg", "foot"):
            lat = (heads[i] - heads.mean(0)) @ left
            side = "L" if lat > 0 else "R"
        if role is not None:
            by_role.setdefault((role, side), []).append(i)
        if core in _NUMBERED and num is not None and side is not None:
            numbered.setdefault((core, side), []).append((num, i))

    depth = np.array([len(_ancestors(i, parents)) for i in range(len(names))])

    def shallowest(cands):
        return min(cands, key=lambda i: (depth[i], i)) if cands else None

    found: dict[str, int] = {}
    for s in SIDES:
        for role in LIMB:
            c = by_role.get((role, s), [])
            if role == "upperleg":          # MakeHuman: pelvis.L is no thigh; 'leg' is the shin in Mixamo
                pass
            if c:
                found[f"{role}.{s}"] = shallowest(c)
        for core, roles in _NUMBERED.items():
            chain = sorted(numbered.get((core, s), []))
            for k, role in enumerate(roles):
                if k < len(chain) and f"{role}.{s}" not in found:
                    found[f"{role}.{s}"] = chain[k][1]
    # Mixamo's 'LeftLeg' is the shin and 'LeftUpLeg' the thigh: when both 'leg' and a real thigh
    # exist, 'leg' is the lower leg (handled by the table); when only 'leg' chains exist, fine too.
    head = shallowest(by_role.get(("head", None), []))
    if head is None:              # Rigify's metarig (spine.006), RiggedFigure: the top midline bone
        sided = {i for (role, side), c in by_role.items() if side is not None for i in c}
        mid = [i for i, nm in enumerate(names) if classify(nm)[1] is None and i not in sided
               and (left is None or abs((heads[i] - heads.mean(0)) @ left) < 0.05 * (np.ptp(h) or 1.0))]
        if mid:
            head = max(mid, key=lambda i: h[i])
    if head is not None:
        found["head"] = head
    for joint, bone in overrides.items():
        if bone in names:
            found[joint] = names.index(bone)

    missing = [j for j in ("head", "upperarm.L", "lowerarm.L", "hand.L", "upperarm.R", "lowerarm.R", "hand.R",
                           "upperleg.L", "lowerleg.L", "foot.L", "upperleg.R", "lowerleg.R", "foot.R")
               if j not in found]
    if missing:
        return found, missing
    if "hips" not in overrides:
        a = [set(_ancestors(found[j], parents)) for j in ("upperleg.L", "upperleg.R", "head")]
        common = a[0] & a[1] & a[2]
        if not common:
            return found, ["hips (no bone is an ancestor of both thighs and the head)"]
        found["hips"] = max(common, key=lambda i: depth[i])
        # a bone named hips/pelvis just above the legs' common ancestor (Quaternius: Body → Hips)
        named = [i for i in _ancestors(found["head"], parents)
                 if depth[i] > depth[found["hips"]] and classify(names[i])[:2] == ("hips", None)]
        if named:
            found["hips"] = max(named, key=lambda i: depth[i])
    hips = found["hips"]
    # spine path: bones strictly between the hips and the head
    path = [i for i in reversed(_ancestors(found["head"], parents)) if depth[i] > depth[hips]][:-1]
    if "neck" not in overrides:
        necks = [i for i in path if classify(names[i])[0] == "neck"]
        if necks:
            found["neck"] = necks[0]
        elif path and h[path[-1]] > 0.5 * (h[found["upperarm.L"]] + h[found["upperarm.R"]]) - 1e-9:
            found["neck"] = path[-1]
    neck = found.get("neck", found["head"])
    torso = [i for i in path if depth[i] < depth[neck]]
    if "chest" not in overrides:
        if not torso:
            return found, ["chest (no bone between the hips and the neck)"]
        frac = (h[torso] - h[hips]) / max(h[neck] - h[hips], 1e-9)
        found["chest"] = torso[int(np.argmin(np.abs(frac - 0.45)))]
    if "spine" not in overrides and torso and torso[0] != found["chest"] and depth[torso[0]] < depth[found["chest"]]:
        found["spine"] = torso[0]
    for s in SIDES:
        if f"clavicle.{s}" in found and f"clavicle.{s}" not in overrides:
            c, u = found[f"clavicle.{s}"], found[f"upperarm.{s}"]
            if c not in _ancestors(u, parents) or c == u:
                del found[f"clavicle.{s}"]
    # a chosen bone must lie below its rig parent's bone (or the hierarchy is not a humanoid's)
    problems = []
    for j, b in found.items():
        p = RIG_PARENT[j]
        while p is not None and p not in found:
            p = RIG_PARENT[p]
        if p is not None and found[p] == b:
            problems.append(f"{j} and {p} are both bone {names[b]!r}")
    return found, problems
