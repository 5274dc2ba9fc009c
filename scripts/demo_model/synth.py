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
Steps 1 and 2 live in body.py and the drawing of step 4 in render.py; this module samples the
camera and the scene, assembles the samples and writes them.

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
import hashlib
import json
import math
import os
import time
from dataclasses import dataclass

import cv2
import numpy as np
from PIL import Image

# POSE_FAMILIES and joint_limits are not used here: test_synth.py reads them through this module.
from body import (JOINT_NAMES, NUM_JOINTS, PARENTS, POSE_FAMILIES, _J, _draw_family,  # noqa: F401
                  _random_colour, _rot, _vertical_extent, forward_kinematics, joint_limits,
                  part_endpoints, sample_person, sample_pose)
from render import _ONE, _SHIFT, _Scene, _View, _fixed, _occluded, _render

VOLUME_XY = 2.5  # interaction volume, spec/taihri.md section 5: x, y in [-2.5, 2.5] m, z in [0, 4] m
VOLUME_Z = 4.0
VISIBLE_MIN_Z = 0.1  # joints nearer than this are labelled not visible
SUPERSAMPLE = 2  # unified-mode images are drawn at 2x and area-downscaled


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
# A person facing the camera: their left is the image right, their up is camera -y.
_BODY_TO_CAMERA = np.diag([1.0, -1.0, -1.0])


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
# Scene sampling (resolution independent: normalised image coordinates or 3D; the
# description it fills, _Scene, is the renderer's input)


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
