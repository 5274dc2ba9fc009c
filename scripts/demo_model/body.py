"""The synthetic person of synth.py: the SMPL-22 skeleton, its joint limits and forward kinematics,
the pose families, and a person's proportions, body parts (tapered capsules) and colours.

Conventions (as in synth.py): body frame x = the person's left, y = up, z = forward, metres.
"""
from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass

import numpy as np

JOINT_NAMES = [
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle",
    "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
]
PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)
NUM_JOINTS = len(JOINT_NAMES)
_J = {name: i for i, name in enumerate(JOINT_NAMES)}

POSE_FAMILIES = {  # family: probability
    "standing": 0.20, "reaching": 0.17, "waving": 0.13, "sitting": 0.15,
    "arms_crossed": 0.12, "handshake": 0.15, "random": 0.08,
}


# ----------------------------------------------------------------------------------------------
# Skeleton

# Bone offsets from the parent joint at rest (standing, arms hanging), body frame, for a 1.72 m adult.
# Right-side joints mirror their left counterparts.
_REST_OFFSETS = {
    "spine1": (0.0, 0.11, -0.02), "spine2": (0.0, 0.135, 0.005), "spine3": (0.0, 0.055, 0.0),
    "neck": (0.0, 0.215, -0.03), "head": (0.0, 0.09, 0.05),
    "left_hip": (0.075, -0.085, -0.01), "left_knee": (0.01, -0.39, 0.0),
    "left_ankle": (0.0, -0.41, -0.035), "left_foot": (0.015, -0.055, 0.12),
    "left_collar": (0.075, 0.12, -0.01), "left_shoulder": (0.12, 0.035, -0.015),
    "left_elbow": (0.0, -0.27, 0.0), "left_wrist": (0.0, -0.255, 0.0),
}
# Which per-person proportion factor scales each bone.
_BONE_GROUP = {
    "spine1": "torso", "spine2": "torso", "spine3": "torso", "neck": "torso", "head": "head",
    "hip": "hips", "knee": "legs", "ankle": "legs", "foot": "feet",
    "collar": "shoulders", "shoulder": "shoulders", "elbow": "arms", "wrist": "arms",
}
_PROPORTION_RANGES = {
    "torso": (0.94, 1.06), "head": (0.93, 1.07), "hips": (0.9, 1.12), "legs": (0.94, 1.06),
    "feet": (0.92, 1.08), "shoulders": (0.9, 1.1), "arms": (0.94, 1.06),
}

# Joint angles are three "semantic" numbers per joint in degrees, the same meaning on both sides
# (the right side is mirrored): for most joints (flex: bone end forward, lateral: towards the
# person's left / away from the midline, twist: about the bone's own axis), each with the sign
# that maps it onto rotations about body x, z and y. Shoulders use (plane of elevation: 0 sideways,
# 90 forward; elevation; internal rotation). Knee and elbow are hinges (flex only).
_ANGLE_SIGNS = {
    "pelvis": (1, -1, 1), "spine1": (1, -1, 1), "spine2": (1, -1, 1), "spine3": (1, -1, 1),
    "neck": (1, -1, 1), "head": (1, -1, 1),
    "left_hip": (-1, 1, -1), "left_knee": (1, 0, 0), "left_ankle": (-1, -1, 1), "left_foot": (0, 0, 0),
    "left_collar": (0, 1, -1), "left_elbow": (-1, 0, 0), "left_wrist": (-1, 1, -1),
}
# Joint limits (degrees) per semantic angle, kept tighter than the anatomical extremes.
_LIMITS = {
    "pelvis": ((-15, 30), (-10, 10), (-20, 20)),
    "spine1": ((-15, 35), (-12, 12), (-15, 15)),
    "spine2": ((-10, 25), (-10, 10), (-15, 15)),
    "spine3": ((-10, 20), (-8, 8), (-12, 12)),
    "neck": ((-25, 35), (-20, 20), (-40, 40)),
    "head": ((-25, 30), (-20, 20), (-40, 40)),
    "left_hip": ((-20, 125), (-25, 45), (-40, 40)),
    "left_knee": ((0, 145), (0, 0), (0, 0)),
    "left_ankle": ((-25, 40), (-15, 15), (-20, 30)),
    "left_foot": ((0, 0), (0, 0), (0, 0)),
    "left_collar": ((0, 0), (-10, 25), (-15, 20)),
    "left_shoulder": ((-40, 135), (0, 170), (-95, 90)),
    "left_elbow": ((0, 150), (0, 0), (0, 0)),
    "left_wrist": ((-60, 60), (-25, 30), (-60, 60)),
}
_MIRROR_X = np.diag([-1.0, 1.0, 1.0])


def _left_name(name: str) -> str:
    return name.replace("right_", "left_")


def _mirror_name(name: str) -> str:
    if name.startswith("left_"):
        return "right_" + name[5:]
    if name.startswith("right_"):
        return "left_" + name[6:]
    return name


def _rot(axis: int, degrees: float) -> np.ndarray:
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    if axis == 0:
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == 1:
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def joint_limits() -> np.ndarray:
    """(22, 3, 2) lower/upper limits in degrees of the semantic joint angles."""
    return np.array([_LIMITS[_left_name(name)] for name in JOINT_NAMES], dtype=float)


def local_rotation(joint: int, angles: np.ndarray) -> np.ndarray:
    """Rotation of `joint` relative to its parent from its three semantic angles (degrees)."""
    name = JOINT_NAMES[joint]
    left = _left_name(name)
    if left == "left_shoulder":
        plane, elevation, internal = angles
        # Swing about a horizontal axis chosen by the plane (no twist at zero elevation), then twist.
        rot = _rot(1, -plane) @ _rot(2, elevation) @ _rot(1, plane) @ _rot(1, -internal)
    else:
        sf, sl, st = _ANGLE_SIGNS[left]
        rot = _rot(0, sf * angles[0]) @ _rot(2, sl * angles[1]) @ _rot(1, st * angles[2])
    if name.startswith("right_"):
        rot = _MIRROR_X @ rot @ _MIRROR_X
    return rot


def forward_kinematics(offsets: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions (22, 3) and global rotations (22, 3, 3) in the body frame, pelvis at 0."""
    positions = np.zeros((NUM_JOINTS, 3))
    rotations = np.empty((NUM_JOINTS, 3, 3))
    rotations[0] = local_rotation(0, angles[0])
    for j in range(1, NUM_JOINTS):
        parent = PARENTS[j]
        positions[j] = positions[parent] + rotations[parent] @ offsets[j]
        rotations[j] = rotations[parent] @ local_rotation(j, angles[j])
    return positions, rotations


# ----------------------------------------------------------------------------------------------
# Pose families


def _arm_down(rng) -> tuple:
    return (rng.uniform(-10, 60), rng.uniform(5, 20), rng.uniform(-10, 30)), rng.uniform(5, 35)


def _arm_reach(rng) -> tuple:
    return (rng.uniform(60, 115), rng.uniform(50, 110), rng.uniform(-20, 20)), rng.uniform(0, 35)


def _arm_wave(rng) -> tuple:
    return (rng.uniform(-10, 45), rng.uniform(70, 115), rng.uniform(-95, -65)), rng.uniform(50, 110)


def _arm_crossed(rng) -> tuple:
    # Forearms level across the chest, just in front of it.
    return (rng.uniform(85, 105), rng.uniform(28, 42), rng.uniform(75, 90)), rng.uniform(88, 108)


def _arm_handshake(rng) -> tuple:
    return (rng.uniform(75, 100), rng.uniform(20, 45), rng.uniform(-10, 20)), rng.uniform(45, 80)


def _arm_on_lap(rng) -> tuple:
    return (rng.uniform(60, 110), rng.uniform(10, 35), rng.uniform(0, 30)), rng.uniform(40, 90)


def _set_arm(angles: np.ndarray, side: str, arm: tuple) -> None:
    shoulder, elbow = arm
    angles[_J[side + "_shoulder"]] = shoulder
    angles[_J[side + "_elbow"], 0] = elbow


def _standing_legs(rng, angles: np.ndarray) -> None:
    stride = rng.uniform(-14, 14) if rng.random() < 0.4 else 0.0  # weight shift or a short step
    for side, sign in (("left", 1.0), ("right", -1.0)):
        angles[_J[side + "_hip"]] = (rng.uniform(-5, 10) + sign * stride, rng.uniform(0, 8),
                                     rng.uniform(-10, 15))
        angles[_J[side + "_knee"], 0] = rng.uniform(0, 15) + max(0.0, -sign * stride)
        angles[_J[side + "_ankle"], 0] = rng.uniform(-5, 10)


def sample_pose(rng: np.random.Generator, family: str) -> np.ndarray:
    """Semantic joint angles (22, 3), degrees, within the joint limits."""
    angles = np.zeros((NUM_JOINTS, 3))
    limits = joint_limits()
    if family == "random":
        low, high = limits[..., 0], limits[..., 1]
        mid, half = (low + high) / 2, (high - low) / 2
        angles = mid + half * rng.uniform(-0.8, 0.8, size=mid.shape)
        angles[0] *= 0.3  # a random pelvis tilt would tip the whole body over
        return np.clip(angles, low, high)

    sides = ["left", "right"]
    rng.shuffle(sides)
    lead, other = sides
    if family == "sitting":
        angles[0] = (rng.uniform(-12, 8), 0, 0)
        for side in ("left", "right"):
            angles[_J[side + "_hip"]] = (rng.uniform(75, 100), rng.uniform(0, 20), rng.uniform(-10, 15))
            angles[_J[side + "_knee"], 0] = rng.uniform(70, 110)
            angles[_J[side + "_ankle"], 0] = rng.uniform(-10, 15)
            _set_arm(angles, side, _arm_on_lap(rng))
        if rng.random() < 0.3:
            _set_arm(angles, lead, _arm_reach(rng) if rng.random() < 0.5 else _arm_wave(rng))
    else:
        _standing_legs(rng, angles)
        arms = {"left": _arm_down(rng), "right": _arm_down(rng)}
        if family == "reaching":
            arms[lead] = _arm_reach(rng)
            if rng.random() < 0.4:
                arms[other] = _arm_reach(rng)
            angles[_J["spine1"], 0] = rng.uniform(0, 25)
        elif family == "waving":
            arms[lead] = _arm_wave(rng)
        elif family == "arms_crossed":
            arms = {"left": _arm_crossed(rng), "right": _arm_crossed(rng)}
        elif family == "handshake":
            arms["right"] = _arm_handshake(rng)
            angles[_J["spine1"], 0] = rng.uniform(0, 12)
        elif family != "standing":
            raise ValueError(f"unknown pose family {family!r}")
        for side, arm in arms.items():
            _set_arm(angles, side, arm)
    # Head turns and body sway, then a small perturbation of everything (larger on the arms).
    angles[_J["neck"]] += rng.normal(0, (6, 5, 12))
    angles[_J["head"]] += rng.normal(0, (6, 5, 12))
    noise = rng.normal(0, 4.0, size=angles.shape)
    for name in ("left_shoulder", "right_shoulder", "left_elbow", "right_elbow"):
        noise[_J[name]] *= 2.0
    angles[_J["left_wrist"]] = rng.uniform(-25, 25, 3)
    angles[_J["right_wrist"]] = rng.uniform(-25, 25, 3)
    return np.clip(angles + noise, limits[..., 0], limits[..., 1])


def _draw_family(rng) -> str:
    names = list(POSE_FAMILIES)
    probs = np.array([POSE_FAMILIES[n] for n in names])
    return names[rng.choice(len(names), p=probs / probs.sum())]


# ----------------------------------------------------------------------------------------------
# Person: proportions, body parts (capsules) and colours

# (colour group, blob, start anchor, end anchor, start radius, end radius, depth bias), anchors are
# (joint, offset in the joint's frame, metres). Parts of one named blob are shaded together, outer
# layers first, so the overlapping capsules of a torso read as one smooth shape. The bias (metres)
# breaks painter's ties: limbs and face details win against the torso they touch. Right-side
# parts mirror the "left" ones.
_SIDE_PARTS = [
    ("shirt", "torso", ("spine1", (0.075, 0, 0)), ("spine2", (0.085, 0, 0)), 0.095, 0.095, 0.0),
    ("shirt", "torso", ("spine2", (0.085, 0, 0)), ("spine3", (0.09, 0.06, 0)), 0.10, 0.10, 0.0),
    ("shirt", "torso", ("spine3", (0.03, 0.12, -0.02)), ("left_shoulder", (0, 0, 0)), 0.06, 0.055, 0.0),
    ("upper_sleeve", "", ("left_shoulder", (0, 0, 0)), ("left_elbow", (0, 0, 0)), 0.05, 0.04, 0.02),
    ("lower_sleeve", "", ("left_elbow", (0, 0, 0)), ("left_wrist", (0, 0, 0)), 0.04, 0.03, 0.02),
    ("skin", "", ("left_wrist", (0, -0.01, 0)), ("left_wrist", (0, -0.085, 0.005)), 0.033, 0.03, 0.03),
    ("pants", "", ("left_hip", (0, 0, 0)), ("left_knee", (0, 0, 0)), 0.085, 0.058, 0.02),
    ("shin", "", ("left_knee", (0, 0, 0)), ("left_ankle", (0, 0, 0)), 0.055, 0.04, 0.02),
    ("shoes", "", ("left_ankle", (0, -0.035, -0.045)), ("left_foot", (0, -0.01, 0.05)), 0.042, 0.035,
     0.02),
]
_CENTRE_PARTS = [
    ("pants", "pelvis", ("left_hip", (0.01, 0.03, 0)), ("right_hip", (-0.01, 0.03, 0)), 0.10, 0.10, 0.0),
    ("pants", "pelvis", ("pelvis", (0, -0.01, 0)), ("spine1", (0, 0, 0)), 0.105, 0.105, 0.0),
    ("shirt", "torso", ("spine1", (0, 0, 0)), ("spine3", (0, 0.05, 0)), 0.11, 0.11, 0.0),
    # The neck sorts as if 5 cm farther: from behind, the hair must cover it.
    ("skin", "", ("neck", (0, -0.03, 0)), ("head", (0, -0.02, -0.01)), 0.05, 0.05, -0.05),
    # The open collar: a front-only cue, hidden by the torso from behind.
    ("skin", "", ("spine3", (0, 0.17, 0.03)), ("spine3", (0, 0.11, 0.085)), 0.03, 0.012, 0.01),
]
# Head parts scale with the head, not with the girth.
_HEAD_PARTS = [
    ("skin", "head", ("head", (0, 0.045, 0.0)), None, 0.09, 0.09, 0.0),  # cranium
    ("skin", "head", ("head", (0, -0.035, 0.025)), None, 0.068, 0.068, 0.0),  # jaw
    ("nose", "", ("head", (0, -0.005, 0.1)), None, 0.016, 0.016, 0.03),
    ("eyes", "", ("head", (0.032, 0.025, 0.083)), None, 0.014, 0.014, 0.01),
    ("eyes", "", ("head", (-0.032, 0.025, 0.083)), None, 0.014, 0.014, 0.01),
    ("mouth", "", ("head", (-0.02, -0.058, 0.078)), ("head", (0.02, -0.058, 0.078)), 0.009, 0.009, 0.01),
]
_SHORT_HAIR = ("hair", "", ("head", (0, 0.055, -0.015)), None, 0.092, 0.092, 0.0)
_LONG_HAIR = ("hair", "", ("head", (0, 0.03, -0.045)), ("head", (0, -0.12, -0.06)), 0.075, 0.06, 0.0)
# Down to the nape, so that a head seen from behind is hair, not a face under a fringe.
_BACK_HAIR = ("hair", "", ("head", (0, 0.03, -0.05)), ("head", (0, -0.045, -0.045)), 0.072, 0.062, 0.0)
_DETAILS = ("nose", "eyes", "mouth")  # too small to shade: drawn flat

_SKIN_TONES = [(255, 224, 196), (241, 194, 167), (224, 172, 138), (234, 190, 160), (198, 134, 98),
               (160, 104, 72), (120, 78, 52), (90, 58, 40)]
_HAIR_COLOURS = [(30, 25, 22), (60, 40, 28), (105, 72, 45), (200, 170, 110), (150, 150, 150),
                 (140, 60, 30), (210, 205, 200)]
_PANTS_COLOURS = [(50, 70, 110), (35, 35, 40), (170, 150, 110), (110, 110, 115), (30, 40, 70)]
_SHOE_COLOURS = [(30, 30, 30), (230, 230, 230), (90, 60, 40), (60, 60, 70)]


@dataclass
class Person:
    offsets: np.ndarray  # (22, 3) bone offsets from the parent, metres, body frame
    height: float  # metres, standing at rest, soles to the top of the head
    part_joints: np.ndarray  # (P, 2) joint index of each capsule end
    part_offsets: np.ndarray  # (P, 2, 3) capsule end offsets in that joint's frame, metres
    part_radii: np.ndarray  # (P, 2) metres
    part_colours: np.ndarray  # (P, 3) RGB 0..255
    part_bias: np.ndarray  # (P,) metres
    part_blob: np.ndarray  # (P,) int: parts with equal ids are sorted and shaded as one
    part_detail: np.ndarray  # (P,) bool: tiny parts drawn flat


def _mirror_part(part: tuple) -> tuple:
    group, blob, start, end, r0, r1, bias = part
    flip = lambda anchor: (_mirror_name(anchor[0]), (-anchor[1][0], anchor[1][1], anchor[1][2]))
    return group, blob, flip(start), flip(end), r0, r1, bias


def _jitter(rng, rgb, amount: float) -> np.ndarray:
    return np.clip(np.asarray(rgb, float) * rng.uniform(1 - amount, 1 + amount, 3), 0, 255)


def _random_colour(rng, sat=(0.1, 0.85), val=(0.2, 0.95)) -> np.ndarray:
    rgb = colorsys.hsv_to_rgb(rng.random(), rng.uniform(*sat), rng.uniform(*val))
    return np.array(rgb) * 255


def _clothing_colours(rng) -> dict:
    skin = _jitter(rng, _SKIN_TONES[rng.integers(len(_SKIN_TONES))], 0.06)
    shirt = _random_colour(rng)
    sleeve = _random_colour(rng) if rng.random() < 0.2 else shirt  # a jacket over the shirt
    long_sleeves = rng.random() < 0.5
    pants = (_random_colour(rng, val=(0.15, 0.8)) if rng.random() < 0.3
             else _jitter(rng, _PANTS_COLOURS[rng.integers(len(_PANTS_COLOURS))], 0.1))
    long_pants = rng.random() < 0.75
    return {
        "skin": skin, "shirt": shirt, "upper_sleeve": sleeve,
        "lower_sleeve": sleeve if long_sleeves else skin,
        "pants": pants, "shin": pants if long_pants else skin,
        "shoes": _jitter(rng, _SHOE_COLOURS[rng.integers(len(_SHOE_COLOURS))], 0.1),
        "hair": _jitter(rng, _HAIR_COLOURS[rng.integers(len(_HAIR_COLOURS))], 0.1),
        "nose": skin * 0.82, "eyes": np.array([35.0, 28.0, 25.0]), "mouth": skin * np.array([0.72, 0.45, 0.45]),
    }


def sample_person(rng: np.random.Generator) -> Person:
    """A random adult: proportions scaled to a height of 1.5-1.95 m, clothes and body parts."""
    factors = {g: rng.uniform(*r) for g, r in _PROPORTION_RANGES.items()}
    offsets = np.zeros((NUM_JOINTS, 3))
    for j, name in enumerate(JOINT_NAMES[1:], start=1):
        rest = np.array(_REST_OFFSETS[_left_name(name)], float)
        if name.startswith("right_"):
            rest[0] = -rest[0]
        offsets[j] = rest * factors[_BONE_GROUP[_left_name(name).replace("left_", "")]]
    girth = rng.uniform(0.85, 1.25)
    colours = _clothing_colours(rng)
    hair = rng.random()
    parts = _CENTRE_PARTS + _SIDE_PARTS + [_mirror_part(p) for p in _SIDE_PARTS]
    head_parts = list(_HEAD_PARTS)
    if hair > 0.1:  # 10% bald
        head_parts += [_SHORT_HAIR, _BACK_HAIR]
    if hair > 0.7:
        head_parts.append(_LONG_HAIR)
    rows = [(p, girth) for p in parts] + [(p, factors["head"]) for p in head_parts]
    blob_ids = {}
    columns = {key: [] for key in ("joints", "offsets", "radii", "colours", "bias", "blob", "detail")}
    for (group, blob, start, end, r0, r1, bias), radius_scale in rows:
        end = end or start
        offset_scale = factors["head"] if start[0] == "head" else 1.0
        columns["joints"].append((_J[start[0]], _J[end[0]]))
        columns["offsets"].append((np.array(start[1]) * offset_scale, np.array(end[1]) * offset_scale))
        columns["radii"].append((r0 * radius_scale, r1 * radius_scale))
        columns["colours"].append(colours[group])
        columns["bias"].append(bias)
        columns["blob"].append(blob_ids.setdefault(blob or len(columns["blob"]), len(blob_ids)))
        columns["detail"].append(group in _DETAILS)
    person = Person(offsets, 0.0, *(np.array(columns[k], dtype=t) for k, t in (
        ("joints", int), ("offsets", float), ("radii", float), ("colours", float), ("bias", float),
        ("blob", int), ("detail", bool))))
    # Everything is linear in one scale factor, so the rest-pose height fixes it exactly.
    low, high = _standing_extent(person)
    rest_height = high - low
    scale = rng.uniform(1.5, 1.95) / rest_height
    person.offsets *= scale
    person.part_offsets *= scale
    person.part_radii *= scale
    person.height = rest_height * scale
    return person


def part_endpoints(person: Person, positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """(P, 2, 3) capsule end points in the body frame for a posed skeleton."""
    joints = person.part_joints
    return positions[joints] + np.einsum("pkij,pkj->pki", rotations[joints], person.part_offsets)


def _standing_extent(person: Person) -> tuple[float, float]:
    """Lowest and highest body point (y, metres) at rest."""
    positions, rotations = forward_kinematics(person.offsets, np.zeros((NUM_JOINTS, 3)))
    return _vertical_extent(person, positions, rotations)


def _vertical_extent(person: Person, positions, rotations) -> tuple[float, float]:
    ends = part_endpoints(person, positions, rotations)[..., 1]
    return float((ends - person.part_radii).min()), float((ends + person.part_radii).max())
