"""Qwen3-VL image preprocessing, equal to transformers' slow Qwen2VLImageProcessor (PIL + numpy).

smart_resize to multiples of patch*merge (32) within [min_pixels, max_pixels], Pillow BICUBIC resize of the
uint8 RGB image, rescale float32(x * (1/255) in float64), normalise (v - mean) / std in float32, duplicate
the frame over temporal_patch_size and cut 16x16 patches into rows in merge-block order
(t, h/2, w/2, h%2, w%2), each row laid out (channel, temporal, py, px).
"""

import math
from dataclasses import dataclass, field
from typing import List, Tuple, Union

import numpy as np
from PIL import Image

ImageLike = Union[str, Image.Image, np.ndarray]  # a path, a PIL image, or an [H, W, 3] uint8 array


def smart_resize(height: int, width: int, factor: int = 32, min_pixels: int = 65536,
                 max_pixels: int = 16777216) -> Tuple[int, int]:
    """transformers' smart_resize: round each side to a multiple of factor (Python round, half to even),
    then scale both sides down (floor) or up (ceil) to land within [min_pixels, max_pixels]."""
    if max(height, width) / min(height, width) > 200:
        raise ValueError(f"aspect ratio must be below 200, got {max(height, width) / min(height, width)}")
    h_bar = round(height / factor) * factor
    w_bar = round(width / factor) * factor
    if h_bar * w_bar > max_pixels:
        beta = math.sqrt((height * width) / max_pixels)
        h_bar = max(factor, math.floor(height / beta / factor) * factor)
        w_bar = max(factor, math.floor(width / beta / factor) * factor)
    elif h_bar * w_bar < min_pixels:
        beta = math.sqrt(min_pixels / (height * width))
        h_bar = math.ceil(height * beta / factor) * factor
        w_bar = math.ceil(width * beta / factor) * factor
    return h_bar, w_bar


@dataclass
class ImageProcessor:
    min_pixels: int = 65536
    max_pixels: int = 16777216
    patch_size: int = 16
    temporal_patch_size: int = 2
    merge_size: int = 2
    image_mean: List[float] = field(default_factory=lambda: [0.5, 0.5, 0.5])
    image_std: List[float] = field(default_factory=lambda: [0.5, 0.5, 0.5])
    rescale_factor: float = 1 / 255

    @classmethod
    def from_dict(cls, d: dict) -> "ImageProcessor":
        """From a preprocessor_config.json dict (size.shortest_edge / longest_edge are the pixel limits)."""
        size = d.get("size") or {}
        return cls(
            min_pixels=d.get("min_pixels", size.get("shortest_edge", 65536)),
            max_pixels=d.get("max_pixels", size.get("longest_edge", 16777216)),
            patch_size=d.get("patch_size", 16),
            temporal_patch_size=d.get("temporal_patch_size", 2),
            merge_size=d.get("merge_size", 2),
            image_mean=list(d.get("image_mean", [0.5, 0.5, 0.5])),
            image_std=list(d.get("image_std", [0.5, 0.5, 0.5])),
            rescale_factor=d.get("rescale_factor", 1 / 255),
        )

    def to_dict(self) -> dict:
        """preprocessor_config.json in the layout Qwen3-VL ships (plus the explicit slow-path defaults)."""
        return {
            "size": {"longest_edge": self.max_pixels, "shortest_edge": self.min_pixels},
            "patch_size": self.patch_size,
            "temporal_patch_size": self.temporal_patch_size,
            "merge_size": self.merge_size,
            "image_mean": list(self.image_mean),
            "image_std": list(self.image_std),
            "do_resize": True,
            "resample": 3,
            "do_rescale": True,
            "rescale_factor": self.rescale_factor,
            "do_normalize": True,
            "do_convert_rgb": True,
            "processor_class": "Qwen3VLProcessor",
            "image_processor_type": "Qwen2VLImageProcessorFast",
        }

    def resized_size(self, width: int, height: int) -> Tuple[int, int]:
        """(width, height) after smart_resize."""
        h, w = smart_resize(height, width, self.patch_size * self.merge_size, self.min_pixels, self.max_pixels)
        return w, h

    def resize(self, image: ImageLike) -> Image.Image:
        """RGB uint8 image resized with Pillow BICUBIC to the smart_resize size."""
        if isinstance(image, str):
            image = Image.open(image)
        elif isinstance(image, np.ndarray):
            image = Image.fromarray(image)
        image = image.convert("RGB")
        return image.resize(self.resized_size(*image.size), resample=Image.BICUBIC)

    def __call__(self, image: ImageLike) -> Tuple[np.ndarray, Tuple[int, int, int]]:
        """-> (pixel_values float32 [grid_h * grid_w, 3 * temporal * patch * patch], grid_thw (1, grid_h, grid_w))."""
        pixels = np.asarray(self.resize(image))  # [H, W, 3] uint8
        x = (pixels.astype(np.float64) * self.rescale_factor).astype(np.float32)
        x = (x - np.array(self.image_mean, dtype=np.float32)) / np.array(self.image_std, dtype=np.float32)
        x = x.transpose(2, 0, 1)  # [C, H, W]
        frames = np.stack([x] * self.temporal_patch_size)  # one image -> temporal_patch_size identical frames
        p, m, tp = self.patch_size, self.merge_size, self.temporal_patch_size
        c, gh, gw = x.shape[0], x.shape[1] // p, x.shape[2] // p
        patches = frames.reshape(1, tp, c, gh // m, m, p, gw // m, m, p).transpose(0, 3, 6, 4, 7, 2, 1, 5, 8)
        return np.ascontiguousarray(patches.reshape(gh * gw, c * tp * p * p)), (1, gh, gw)


def preprocess(image: ImageLike, **settings) -> Tuple[np.ndarray, Tuple[int, int, int]]:
    """ImageProcessor(**settings)(image), e.g. preprocess(rgb_uint8, min_pixels=8192, max_pixels=65536)."""
    return ImageProcessor(**settings)(image)
