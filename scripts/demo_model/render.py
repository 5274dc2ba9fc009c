"""The renderer of synth.py: a scene description and a posed person drawn as shaded capsules over
the background, occluders in front (painter's algorithm, cv2 with sub-pixel fixed point), then the
colour cast, blur and noise; and which labelled points an occluder hides.

Coordinates: the camera frame x right, y down, z forward (metres); image coordinates are
continuous (pixel (i, j) covers [i, i+1] x [j, j+1]).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from body import Person

RENDER_NEAR_Z = 0.02  # the renderer clips geometry to this plane so nothing behind the camera is drawn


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
