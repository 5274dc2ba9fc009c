"""Deterministic synthetic close-range human images with 2D and 3D SMPL-22 keypoint labels.

In the spirit of TAIHRI's CloseHRI set: one person 0.5 to 3 m in front of a robot-mounted pinhole
camera, often truncated by the frame, sometimes occluded, in a simple indoor-looking scene.

Each sample is a pure function of (seed, split, index):
  1. person: height 1.5-1.95 m, per-person limb/width proportions and girth, skin, hair and clothes;
  2. pose: a family (standing, reaching, waving, sitting, arms_crossed, handshake, random) gives
     joint angles, perturbed and clipped to joint limits, turned into 3D joints by forward
     kinematics over the SMPL kinematic tree (so bone lengths never depend on the pose);
  3. camera: focal 400-1400 px, principal point near the centre, pitch +-25 deg, roll +-10 deg, the
     person's chest or pelvis 0.5-3 m deep anywhere near the frame and yawed anywhere (front-facing
     more likely); placements are redrawn until every joint lies in TAIHRI's interaction volume
     (spec/taihri.md section 5) and the implied camera height is plausible;
  4. image: background (room with floor and wall, gradient or clutter, smooth texture), the body as
     shaded tapered capsules and spheres drawn far to near (painter's algorithm), occluders in
     front, then a colour cast, sometimes blur and, rarely, mild noise.

Conventions: body frame x = the person's left, y = up, z = forward; camera frame x right, y down,
z forward (metres). 2D coordinates are continuous: the image covers [0, W] x [0, H], pixel (i, j)
covers [i, i+1] x [j, j+1], and u = fx * x / z + cx exactly.

Modes: native (the camera's own image, W = round(f * r)) or unified_focal=U, the same scene as if the
native image had been focal-unified to focal length U (spec/taihri.md section 2): size
int(W * U / f) x int(H * U / f), fx = fy = U, principal point scaled with the size. Unified images
are rendered directly at that size with 2x supersampling and an area downscale.

CLI: synth.py --out DIR --split test --count 200 --seed 0 [--unified-focal 200 | --native]
     [--preview N]   (writes DIR/NNNNNN.png, DIR/labels.json and, with --preview, DIR/preview.png)
"""
from __future__ import annotations

import argparse
import colorsys
import hashlib
import json
import math
import os
import time
from dataclasses import dataclass

import cv2
import numpy as np
from PIL import Image

JOINT_NAMES = [
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle",
    "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
]
PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)
NUM_JOINTS = len(JOINT_NAMES)
_J = {name: i for i, name in enumerate(JOINT_NAMES)}

VOLUME_XY = 2.5  # interaction volume, spec/taihri.md section 5: x, y in [-2.5, 2.5] m, z in [0, 4] m
VOLUME_Z = 4.0
VISIBLE_MIN_Z = 0.1  # joints nearer than this are labelled not visible
RENDER_NEAR_Z = 0.02  # the renderer clips geometry to this plane so nothing behind the camera is drawn
SUPERSAMPLE = 2  # unified-mode images are drawn at 2x and area-downscaled

POSE_FAMILIES = {  # family: probability
    "standing": 0.20, "reaching": 0.17, "waving": 0.13, "sitting": 0.15,
    "arms_crossed": 0.12, "handshake": 0.15, "random": 0.08,
}


@dataclass
class Sample:
    image: np.ndarray  # uint8 H x W x 3, RGB
    fx: float
    fy: float
    cx: float
    cy: float
    joints2d: np.ndarray  # float64 (22, 2), pixels, may lie outside the frame
    joints3d: np.ndarray  # float64 (22, 3), metres, camera frame
    visible: np.ndarray  # bool (22,)
    pose: str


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
# A person facing the camera: their left is the image right, their up is camera -y.
_BODY_TO_CAMERA = np.diag([1.0, -1.0, -1.0])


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


# ----------------------------------------------------------------------------------------------
# Camera and placement


@dataclass
class _Camera:
    f: float
    width: int
    height: int
    cx: float
    cy: float
    tilt: np.ndarray  # gravity-aligned camera frame -> camera frame
    height_m: float  # camera height above the floor, metres


def _sample_intrinsics(rng) -> tuple[float, int, int, float, float]:
    f = rng.uniform(400, 1400)
    width = int(round(f * rng.uniform(0.75, 1.15)))
    height = int(round(width * (0.75 if rng.random() < 0.7 else 0.625)))  # 4:3 or 16:10
    cx = width * (0.5 + rng.uniform(-0.05, 0.05))
    cy = height * (0.5 + rng.uniform(-0.05, 0.05))
    return f, width, height, cx, cy


# Share of people yawed near the camera (the rest are yawed uniformly).
FACING_SHARE = 0.6


def _place_person(rng, positions: np.ndarray, floor_y: float, facing_share: float = FACING_SHARE):
    """Camera pose and intrinsics: returns (camera, body-to-camera rotation, translation).

    Redraws until the joints lie in the interaction volume, at least six project into the frame
    and the implied camera height is plausible; after 64 tries the last draw is kept."""
    f, width, height, cx, cy = _sample_intrinsics(rng)
    for _ in range(64):
        target = _J["pelvis"] if rng.random() < 0.5 else _J["spine3"]
        depth = rng.uniform(0.5, 3.0)
        u = cx + width * np.clip(rng.normal(0, 0.2), -0.55, 0.55)
        v = cy + height * np.clip(rng.normal(0, 0.2), -0.55, 0.55)
        tilt = _rot(2, rng.uniform(-10, 10)) @ _rot(0, rng.uniform(-25, 25))
        yaw = np.clip(rng.normal(0, 25), -60, 60) if rng.random() < facing_share else rng.uniform(-180, 180)
        target_cam = depth * np.array([(u - cx) / f, (v - cy) / f, 1.0])
        target_level = tilt.T @ target_cam  # in the gravity-aligned camera frame (y down)
        # yaw 0 faces the camera along the horizontal line of sight to the target.
        sight = math.degrees(math.atan2(target_level[0], target_level[2]))
        rotation = tilt @ _rot(1, sight + yaw) @ _BODY_TO_CAMERA
        translation = target_cam - rotation @ positions[target]
        joints = positions @ rotation.T + translation
        camera_height = positions[target, 1] - floor_y + target_level[1]
        in_front = joints[:, 2] > VISIBLE_MIN_Z
        ju = f * joints[:, 0] / np.where(in_front, joints[:, 2], 1.0) + cx
        jv = f * joints[:, 1] / np.where(in_front, joints[:, 2], 1.0) + cy
        in_frame = in_front & (ju >= 0) & (ju < width) & (jv >= 0) & (jv < height)
        if (_in_volume(joints) and 0.3 <= camera_height <= 2.1 and in_frame.sum() >= 6):
            break
    camera = _Camera(f, width, height, cx, cy, tilt, camera_height)
    return camera, rotation, translation


def _in_volume(points: np.ndarray) -> bool:
    return bool((np.abs(points[:, :2]) <= VOLUME_XY).all()
                and (points[:, 2] >= 0).all() and (points[:, 2] <= VOLUME_Z).all())


# ----------------------------------------------------------------------------------------------
# Scene description (resolution independent: normalised image coordinates or 3D)


@dataclass
class _Scene:
    background: list  # draw operations, see _draw_background
    occluders: list  # (polygon (K, 2) normalised, fill RGB, outline RGB)
    light: np.ndarray  # unit 2D direction towards the light, image coordinates
    brightness: float
    gains: np.ndarray  # per-channel colour cast
    blur: float  # Gaussian sigma as a fraction of the image width (0: none)
    noise: float  # noise sigma in grey levels (0: none)


def _rect_polygon(cx, cy, w, h, angle_deg) -> np.ndarray:
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
    return corners @ np.array([[c, s], [-s, c]]) + (cx, cy)


def _ellipse_polygon(cx, cy, a, b, angle_deg) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, 28, endpoint=False)
    return np.stack([a * np.cos(t), b * np.sin(t)], 1) @ _rot(2, angle_deg)[:2, :2].T + (cx, cy)


def _background_field(rng, corners: np.ndarray) -> np.ndarray:
    """Low-resolution background (rows, cols, 3): a bilinear gradient between four corner colours
    plus, often, smooth low-amplitude bumps (they survive PNG compression, per-pixel noise would not)."""
    rows, cols = int(rng.integers(4, 8)), int(rng.integers(5, 10))
    y = np.linspace(0, 1, rows)[:, None, None]
    x = np.linspace(0, 1, cols)[None, :, None]
    field = (corners[0, 0] * (1 - x) * (1 - y) + corners[0, 1] * x * (1 - y)
             + corners[1, 0] * (1 - x) * y + corners[1, 1] * x * y)
    if rng.random() < 0.6:
        field = field + rng.uniform(-1, 1, (rows, cols, 1)) * rng.uniform(3, 10)
    return field


def _sample_background(rng, camera: _Camera, max_depth: float) -> list:
    kind = rng.choice(["room", "gradient", "clutter"], p=[0.5, 0.3, 0.2])
    wall = _random_colour(rng, sat=(0.0, 0.35), val=(0.45, 0.95))
    corners = wall * rng.uniform(0.75, 1.2, (2, 2, 1))
    if kind == "gradient":
        other = _random_colour(rng, sat=(0, 0.5), val=(0.3, 0.95))
        corners = np.array([[wall, wall], [other, other]])  # top to bottom
        if rng.random() < 0.5:
            corners = corners.transpose(1, 0, 2)  # left to right
    ops = [("field", _background_field(rng, corners))]
    count = {"room": rng.integers(0, 4), "gradient": rng.integers(0, 3), "clutter": rng.integers(5, 13)}[kind]
    for _ in range(count):
        poly = _rect_polygon(rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0.05, 0.5),
                             rng.uniform(0.05, 0.6), 0.0)
        ops.append(("polygon", poly, _random_colour(rng, sat=(0, 0.6), val=(0.2, 0.9))))
    if kind == "room":
        floor = _random_colour(rng, sat=(0.0, 0.5), val=(0.2, 0.7))
        tiles = rng.uniform(0.3, 1.0) if rng.random() < 0.4 else 0.0
        wall_depth = max_depth + rng.uniform(0.3, 2.5)
        ops.append(("floor", camera.tilt, camera.height_m, wall_depth, floor,
                    floor * rng.uniform(0.6, 0.9), tiles))
    return ops


def _sample_occluders(rng, joints_norm: np.ndarray) -> list:
    occluders = []
    if rng.random() >= 0.3:
        return occluders
    for _ in range(rng.integers(1, 3)):
        anchor = joints_norm[rng.integers(NUM_JOINTS)] + rng.normal(0, 0.08, 2)
        kind = rng.choice(["box", "ellipse", "pole", "table"])
        if kind == "box":
            poly = _rect_polygon(*anchor, rng.uniform(0.08, 0.35), rng.uniform(0.08, 0.35),
                                 rng.uniform(-20, 20))
        elif kind == "ellipse":
            poly = _ellipse_polygon(*anchor, rng.uniform(0.04, 0.18), rng.uniform(0.04, 0.18),
                                    rng.uniform(0, 180))
        elif kind == "pole":
            poly = _rect_polygon(anchor[0], 0.5, rng.uniform(0.03, 0.08), 1.2, rng.uniform(-8, 8))
        else:  # a table edge across the bottom of the frame
            top = rng.uniform(0.7, 0.9)
            poly = np.array([[-0.1, top + rng.uniform(-0.05, 0.05)], [1.1, top + rng.uniform(-0.05, 0.05)],
                             [1.1, 1.1], [-0.1, 1.1]])
        fill = _random_colour(rng, sat=(0.1, 0.9), val=(0.2, 0.95))
        occluders.append((poly, fill, fill * 0.6))
    return occluders


def _sample_scene(rng, camera: _Camera, joints: np.ndarray) -> _Scene:
    joints_norm = np.stack([(camera.f * joints[:, 0] / np.maximum(joints[:, 2], 1e-3) + camera.cx)
                            / camera.width,
                            (camera.f * joints[:, 1] / np.maximum(joints[:, 2], 1e-3) + camera.cy)
                            / camera.height], 1)
    background = _sample_background(rng, camera, float(joints[:, 2].max()))
    occluders = _sample_occluders(rng, joints_norm)
    light_angle = math.radians(rng.uniform(-150, -30))  # mostly from above
    return _Scene(
        background=background, occluders=occluders,
        light=np.array([math.cos(light_angle), math.sin(light_angle)]),
        brightness=rng.uniform(0.75, 1.15), gains=rng.uniform(0.92, 1.08, 3),
        blur=rng.uniform(0.001, 0.005) if rng.random() < 0.3 else 0.0,
        noise=rng.uniform(1.0, 3.0) if rng.random() < 0.08 else 0.0)


# ----------------------------------------------------------------------------------------------
# Rendering

# Concentric shading layers of a capsule: (radius scale, brightness, shift towards the light in
# radii). Drawn outermost first, they fake a Lambertian cylinder: dark rim, lit centre.
_SHADE_LAYERS = ((1.0, 0.62, 0.0), (0.8, 0.8, 0.12), (0.58, 0.93, 0.24), (0.32, 1.04, 0.38))
_FLAT_LAYER = ((1.0, 0.9, 0.0),)
_SHIFT = 3  # cv2 fixed-point bits for sub-pixel drawing
_ONE = 1 << _SHIFT


@dataclass
class _View:
    """Where the scene lands on the drawing canvas (`scale` x the output image)."""
    fx: float
    cx: float
    cy: float
    width: int  # output image size
    height: int
    scale: int  # supersampling factor

    def to_canvas(self, uv: np.ndarray) -> np.ndarray:
        # cv2 puts integer coordinates at pixel centres; labels use continuous coordinates.
        return uv * self.scale - 0.5

    def project(self, points: np.ndarray) -> np.ndarray:
        return np.stack([self.fx * points[:, 0] / points[:, 2] + self.cx,
                         self.fx * points[:, 1] / points[:, 2] + self.cy], 1)


def _fixed(points: np.ndarray) -> np.ndarray:
    return np.round(np.clip(points, -1e6, 1e6) * _ONE).astype(np.int32)


def _fill_capsule(canvas, p0, r0, p1, r1, colour) -> None:
    """Tapered capsule: two end discs and the quad between them (points in canvas pixels)."""
    for (x, y), r in ((p0, r0), (p1, r1)):
        cv2.circle(canvas, (int(x * _ONE), int(y * _ONE)), max(1, int(r * _ONE)), colour, -1,
                   cv2.LINE_AA, _SHIFT)
    ax, ay = p1[0] - p0[0], p1[1] - p0[1]
    length = math.hypot(ax, ay)
    if length > 1e-6:
        nx, ny = -ay / length, ax / length
        quad = np.array([[p0[0] + nx * r0, p0[1] + ny * r0], [p1[0] + nx * r1, p1[1] + ny * r1],
                         [p1[0] - nx * r1, p1[1] - ny * r1], [p0[0] - nx * r0, p0[1] - ny * r0]])
        cv2.fillConvexPoly(canvas, (quad * _ONE).astype(np.int32), colour, cv2.LINE_AA, _SHIFT)


def _part_on_canvas(view: _View, a, b, ra, rb, canvas_shape):
    """Canvas end points (2, 2) and radii (2,) of a capsule, clipped at the near plane; None when
    nothing of it can land on the canvas."""
    if a[2] < RENDER_NEAR_Z and b[2] < RENDER_NEAR_Z:
        return None
    if a[2] < RENDER_NEAR_Z or b[2] < RENDER_NEAR_Z:
        t = (RENDER_NEAR_Z - a[2]) / (b[2] - a[2])
        cut, rcut = a + t * (b - a), ra + t * (rb - ra)
        a, ra = (cut, rcut) if a[2] < RENDER_NEAR_Z else (a, ra)
        b, rb = (cut, rcut) if b[2] < RENDER_NEAR_Z else (b, rb)
    uv = view.to_canvas(view.project(np.stack([a, b])))
    radii = view.scale * view.fx * np.array([ra / a[2], rb / b[2]])
    limit = 4.0 * max(canvas_shape[:2])  # keeps cv2's fixed point in range
    radii = np.minimum(radii, limit)
    low, high = uv.min(0) - radii.max(), uv.max(0) + radii.max()
    if high[0] < 0 or high[1] < 0 or low[0] > canvas_shape[1] or low[1] > canvas_shape[0]:
        return None
    return np.clip(uv, -50 * limit, 50 * limit).tolist(), radii.tolist()


def _draw_body(canvas, view: _View, ends: np.ndarray, person: Person, light: np.ndarray,
               tint: np.ndarray) -> None:
    """Painter's algorithm over blobs, sorted by the mean distance of their parts' middles."""
    key = np.linalg.norm(ends.mean(axis=1), axis=1) - person.part_bias
    blobs = np.unique(person.part_blob)
    blob_key = np.array([key[person.part_blob == blob].mean() for blob in blobs])
    for blob in blobs[np.argsort(-blob_key)]:
        members = []
        for p in np.flatnonzero(person.part_blob == blob):
            placed = _part_on_canvas(view, *ends[p], *person.part_radii[p], canvas.shape)
            if placed is not None:
                members.append((p, *placed))
        if not members:
            continue
        layers = _FLAT_LAYER if person.part_detail[members[0][0]] else _SHADE_LAYERS
        lx, ly = light.tolist()
        for radius_scale, gain, shift in layers:
            for p, ((u0, v0), (u1, v1)), (r0, r1) in members:
                colour = np.minimum(person.part_colours[p] * (gain * tint), 255).tolist()
                _fill_capsule(canvas, (u0 + lx * shift * r0, v0 + ly * shift * r0), r0 * radius_scale,
                              (u1 + lx * shift * r1, v1 + ly * shift * r1), r1 * radius_scale, colour)


def _draw_floor(canvas, view: _View, tint, tilt, camera_height, wall_depth, near_colour, far_colour,
                tiles) -> None:
    """Floor plane (camera_height below the camera) meeting a wall at wall_depth, perspective-correct."""
    h, w = canvas.shape[:2]
    edge = np.array([[-40.0, camera_height, wall_depth], [40.0, camera_height, wall_depth]]) @ tilt.T
    if (edge[:, 2] < RENDER_NEAR_Z).any():
        return
    (u0, v0), (u1, v1) = view.to_canvas(view.project(edge))
    # Rows of the floor-wall line across the canvas; below them is all floor, above all wall.
    slope = (v1 - v0) / (u1 - u0)
    left, right = v0 + slope * (-1 - u0), v0 + slope * (w + 1 - u0)
    top = int(np.clip(math.floor(min(left, right)), 0, h))
    bottom = int(np.clip(math.ceil(max(left, right)) + 1, 0, h))
    ramp = np.stack([far_colour * tint, near_colour * tint])[:, None]  # far (top) to near (bottom)
    ramp = cv2.resize(np.clip(ramp, 0, 255).astype(np.uint8), (w, h), interpolation=cv2.INTER_LINEAR)
    canvas[bottom:] = ramp[bottom:]
    if bottom > top:  # antialiased blend only in the band the line crosses
        mask = np.zeros((bottom - top, w), np.uint8)
        polygon = np.array([[-1, left - top], [w + 1, right - top], [w + 1, h], [-1, h]])
        cv2.fillConvexPoly(mask, _fixed(polygon), 255, cv2.LINE_AA, _SHIFT)
        weight = mask.astype(np.float32) * np.float32(1 / 255)
        canvas[top:bottom] = cv2.blendLinear(ramp[top:bottom], canvas[top:bottom], weight, 1 - weight)
    if tiles > 0:
        _draw_tiles(canvas, view, tilt, camera_height, wall_depth, near_colour * 0.8 * tint, tiles)


def _draw_tiles(canvas, view: _View, tilt, camera_height, wall_depth, colour, tiles) -> None:
    """Grout lines of square floor tiles, clipped at the near plane."""
    across = np.arange(-6.0, 6.0 + 1e-9, tiles)
    along = np.arange(tiles, wall_depth, tiles)
    starts = np.concatenate([np.stack([across, np.full_like(across, 0.15)], 1),
                             np.stack([np.full_like(along, -6.0), along], 1)])
    ends = np.concatenate([np.stack([across, np.full_like(across, wall_depth)], 1),
                           np.stack([np.full_like(along, 6.0), along], 1)])
    lines = np.stack([starts, ends], 1)  # (L, 2, [x, z]) on the floor
    lines = np.insert(lines, 1, camera_height, axis=2) @ tilt.T  # (L, 2, 3) camera frame
    z = lines[..., 2]
    lines = lines[(z >= RENDER_NEAR_Z).any(axis=1)]
    z = lines[..., 2]
    near = z < RENDER_NEAR_Z  # at most one end of a kept line
    t = np.clip((RENDER_NEAR_Z - z[:, ::-1]) / (z - z[:, ::-1] + 1e-12), 0, 1)[..., None]
    lines = np.where(near[..., None], lines[:, ::-1] + t * (lines - lines[:, ::-1]), lines)
    uv = view.to_canvas(view.project(lines.reshape(-1, 3))).reshape(-1, 2, 2)
    thickness = max(1, int(round(0.004 * canvas.shape[1])))
    cv2.polylines(canvas, list(_fixed(uv)), False, np.minimum(colour, 255).tolist(), thickness,
                  cv2.LINE_AA, _SHIFT)


def _draw_background(view: _View, ops: list, tint: np.ndarray) -> np.ndarray:
    size = (view.width * view.scale, view.height * view.scale)
    canvas = None
    for op in ops:
        if op[0] == "field":
            field = np.clip(op[1] * tint, 0, 255).astype(np.uint8)
            canvas = cv2.resize(field, size, interpolation=cv2.INTER_CUBIC)
        elif op[0] == "polygon":
            points = _fixed(view.to_canvas(op[1] * (view.width, view.height)))
            cv2.fillPoly(canvas, [points], np.minimum(op[2] * tint, 255).tolist(), cv2.LINE_AA, _SHIFT)
        elif op[0] == "floor":
            _draw_floor(canvas, view, tint, *op[1:])
    return canvas


def _draw_occluders(canvas, view: _View, occluders: list, tint: np.ndarray) -> None:
    thickness = max(1, int(round(0.006 * canvas.shape[1])))
    for polygon, fill, outline in occluders:
        points = _fixed(view.to_canvas(polygon * (view.width, view.height)))
        cv2.fillPoly(canvas, [points], np.minimum(fill * tint, 255).tolist(), cv2.LINE_AA, _SHIFT)
        cv2.polylines(canvas, [points], True, np.minimum(outline * tint, 255).tolist(), thickness,
                      cv2.LINE_AA, _SHIFT)


def _render(view: _View, scene: _Scene, person: Person, ends: np.ndarray, noise_rng) -> np.ndarray:
    tint = scene.gains * scene.brightness  # colour cast and exposure, applied to every colour drawn
    canvas = _draw_background(view, scene.background, tint)
    _draw_body(canvas, view, ends, person, scene.light, tint)
    _draw_occluders(canvas, view, scene.occluders, tint)
    if view.scale > 1:
        canvas = cv2.resize(canvas, (view.width, view.height), interpolation=cv2.INTER_AREA)
    if scene.blur > 0:
        canvas = cv2.GaussianBlur(canvas, (0, 0), scene.blur * view.width)
    if scene.noise > 0:
        noise = noise_rng.normal(0, scene.noise, canvas.shape).astype(np.float32)
        canvas = np.clip(canvas + noise + 0.5, 0, 255).astype(np.uint8)
    return canvas


def _occluded(points: np.ndarray, view: _View, occluders: list) -> np.ndarray:
    size = np.array([view.width, view.height], float)
    hidden = np.zeros(len(points), bool)
    for polygon, _, _ in occluders:
        contour = (polygon * size).astype(np.float32).reshape(-1, 1, 2)
        for j, (u, v) in enumerate(points):
            if abs(u) < 1e6 and abs(v) < 1e6:
                hidden[j] |= cv2.pointPolygonTest(contour, (float(u), float(v)), False) >= 0
    return hidden


# ----------------------------------------------------------------------------------------------
# Samples


def _split_words(split: str) -> list[int]:
    digest = hashlib.sha256(split.encode("utf-8")).digest()
    return [int.from_bytes(digest[i:i + 4], "little") for i in range(0, 16, 4)]


def _rngs(seed: int, split: str, index: int) -> tuple[np.random.Generator, np.random.Generator]:
    if seed < 0 or index < 0:
        raise ValueError(f"seed and index must be non-negative (got {seed}, {index})")
    sequence = np.random.SeedSequence([seed, *_split_words(split), index])
    scene_seed, noise_seed = sequence.spawn(2)
    return np.random.default_rng(scene_seed), np.random.default_rng(noise_seed)


def make_sample(seed: int, split: str, index: int, *, unified_focal: float | None = None,
                native: bool = False, facing_share: float = FACING_SHARE) -> Sample:
    """Sample `index` of `split`; a pure function of (seed, split, index).

    unified_focal=U renders the scene focal-unified to focal length U (small images); native=True
    (or neither) renders the camera's own image. joints3d is the same in both modes. A
    facing_share under FACING_SHARE shows more people from behind (a training-only skew)."""
    if unified_focal is not None and native:
        raise ValueError("choose unified_focal or native, not both")
    if unified_focal is not None and not unified_focal > 0:
        raise ValueError(f"unified_focal must be positive (got {unified_focal})")
    rng, noise_rng = _rngs(seed, split, index)
    person = sample_person(rng)
    family = _draw_family(rng)
    angles = sample_pose(rng, family)
    positions, rotations = forward_kinematics(person.offsets, angles)
    floor_y = _vertical_extent(person, positions, rotations)[0]
    camera, rotation, translation = _place_person(rng, positions, floor_y, facing_share)
    joints3d = positions @ rotation.T + translation
    scene = _sample_scene(rng, camera, joints3d)

    if unified_focal is None:
        view = _View(camera.f, camera.cx, camera.cy, camera.width, camera.height, 1)
    else:
        width = int(camera.width * unified_focal / camera.f)
        height = int(camera.height * unified_focal / camera.f)
        if width < 8 or height < 8:
            raise ValueError(f"unified_focal {unified_focal} gives a {width}x{height} image")
        view = _View(float(unified_focal), camera.cx * width / camera.width,
                     camera.cy * height / camera.height, width, height, SUPERSAMPLE)
    ends = part_endpoints(person, positions, rotations) @ rotation.T + translation
    image = _render(view, scene, person, ends, noise_rng)

    in_front = joints3d[:, 2] > VISIBLE_MIN_Z
    joints2d = view.project(joints3d)  # behind the camera the projection is meaningless but finite
    inside = ((joints2d[:, 0] >= 0) & (joints2d[:, 0] < view.width)
              & (joints2d[:, 1] >= 0) & (joints2d[:, 1] < view.height))
    visible = in_front & inside & ~_occluded(joints2d, view, scene.occluders)
    return Sample(image=image, fx=view.fx, fy=view.fx, cx=view.cx, cy=view.cy,
                  joints2d=joints2d, joints3d=joints3d, visible=visible, pose=family)


# ----------------------------------------------------------------------------------------------
# Command line


def sample_label(sample: Sample, image_name: str) -> dict:
    return {
        "image": image_name, "fx": round(sample.fx, 4), "fy": round(sample.fy, 4),
        "cx": round(sample.cx, 4), "cy": round(sample.cy, 4),
        "width": int(sample.image.shape[1]), "height": int(sample.image.shape[0]), "pose": sample.pose,
        "joints2d": [[round(float(u), 4), round(float(v), 4)] for u, v in sample.joints2d],
        "joints3d": [[round(float(c), 5) for c in p] for p in sample.joints3d],
        "visible": [bool(v) for v in sample.visible],
    }


def _side_colour(name: str) -> tuple:
    if name.startswith("left_"):
        return (235, 60, 50)
    if name.startswith("right_"):
        return (50, 120, 255)
    return (60, 220, 60)


def preview_sheet(samples: list[Sample], indices: list[int], cell=(320, 240), columns=5) -> np.ndarray:
    """Contact sheet: each sample scaled into a cell with its skeleton; person's left in red, right
    in blue, centre in green; hollow circles are joints labelled not visible."""
    rows = (len(samples) + columns - 1) // columns
    sheet = np.full((rows * (cell[1] + 18), columns * cell[0], 3), 40, np.uint8)
    for k, (sample, index) in enumerate(zip(samples, indices)):
        h, w = sample.image.shape[:2]
        scale = min(cell[0] / w, cell[1] / h)
        image = cv2.resize(sample.image, (int(w * scale), int(h * scale)), interpolation=cv2.INTER_LINEAR)
        tile = np.full((cell[1] + 18, cell[0], 3), 40, np.uint8)
        tile[18:18 + image.shape[0], :image.shape[1]] = image
        points = sample.joints2d * scale - 0.5 + (0, 18)
        for j in range(1, NUM_JOINTS):
            a, b = points[j], points[PARENTS[j]]
            if np.all(np.abs([a, b]) < 1e4):
                cv2.line(tile, tuple(int(c) for c in _fixed(a)), tuple(int(c) for c in _fixed(b)),
                         _side_colour(JOINT_NAMES[j]), 1, cv2.LINE_AA, _SHIFT)
        for j, (u, v) in enumerate(points):
            if abs(u) < 1e4 and abs(v) < 1e4:
                cv2.circle(tile, (int(u * _ONE), int(v * _ONE)), 3 * _ONE, _side_colour(JOINT_NAMES[j]),
                           -1 if sample.visible[j] else 1, cv2.LINE_AA, _SHIFT)
        cv2.putText(tile, f"{index} {sample.pose} z={sample.joints3d[0, 2]:.1f}m", (4, 13),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
        r, c = divmod(k, columns)
        sheet[r * tile.shape[0]:(r + 1) * tile.shape[0], c * cell[0]:(c + 1) * cell[0]] = tile
    return sheet


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--split", default="test")
    parser.add_argument("--count", type=int, default=0, help="images to write (indices 0..count-1)")
    parser.add_argument("--seed", type=int, default=0)
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--unified-focal", type=float, help="render focal-unified to this focal length")
    mode.add_argument("--native", action="store_true", help="render the camera's own image (default)")
    parser.add_argument("--preview", type=int, default=0, help="also write preview.png of N samples")
    args = parser.parse_args()
    if args.count <= 0 and args.preview <= 0:
        parser.error("nothing to do: give --count and/or --preview")
    os.makedirs(args.out, exist_ok=True)
    make = lambda i: make_sample(args.seed, args.split, i, unified_focal=args.unified_focal)

    if args.count > 0:
        labels, render_seconds = [], 0.0
        for i in range(args.count):
            start = time.perf_counter()
            sample = make(i)
            render_seconds += time.perf_counter() - start
            name = f"{i:06d}.png"
            Image.fromarray(sample.image).save(os.path.join(args.out, name), compress_level=9)
            labels.append(sample_label(sample, name))
        with open(os.path.join(args.out, "labels.json"), "w") as f:
            json.dump(labels, f)
        print(f"wrote {args.count} images to {args.out} "
              f"({1000 * render_seconds / args.count:.1f} ms per sample to generate)")
    if args.preview > 0:
        indices = list(range(args.preview))
        sheet = preview_sheet([make(i) for i in indices], indices)
        Image.fromarray(sheet).save(os.path.join(args.out, "preview.png"))
        print(f"wrote {os.path.join(args.out, 'preview.png')}")


if __name__ == "__main__":
    main()
