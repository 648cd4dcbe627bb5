"""Alpha-over of a straight-alpha blanket layer onto the original photo (dissertation 4.5),
and the one way an augmented frame is made from a layer: ``augment`` and ``composite``
both call ``write_augmented``, so their frames are the same bytes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image


def to_layer(render_rgba: np.ndarray) -> np.ndarray:
    """(H, W, 4) float straight-alpha render -> (H, W, 4) uint8 straight-alpha layer, as a
    layer PNG stores it: each channel rounded to 1/255, colour 0 where alpha is 0."""
    layer = np.rint(np.clip(render_rgba, 0.0, 1.0) * 255.0).astype(np.uint8)
    layer[layer[..., 3] == 0, :3] = 0
    return layer


def alpha_over(background: np.ndarray, layer: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 photo, (H, W, 4) straight-alpha layer (uint8, or float in [0, 1])
    -> (H, W, 3) uint8.

    Where alpha is 0 the photo's pixel is returned bit for bit; elsewhere
    out = a * rgb + (1 - a) * photo, rounded.
    """
    bg = np.asarray(background)
    if bg.shape[:2] != layer.shape[:2]:
        raise ValueError(f"render is {layer.shape[1]}x{layer.shape[0]} but the frame is {bg.shape[1]}x{bg.shape[0]}")
    rgba = layer.astype(np.float32) / np.float32(255.0) if layer.dtype == np.uint8 else layer
    if bg.dtype != np.uint8:
        return _mix(bg, rgba)
    # Only the rows and columns the blanket reaches are mixed, as blending the whole frame
    # dominates the composite's time at full size; the rest is the photo, copied.
    alpha = rgba[..., 3]
    rows, cols = np.flatnonzero(alpha.any(axis=1)), np.flatnonzero(alpha.any(axis=0))
    out = np.array(bg, dtype=np.uint8, order="C")
    if rows.size:
        box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
        out[box] = _mix(bg[box], rgba[box])
    return out


def _mix(bg: np.ndarray, render_rgba: np.ndarray) -> np.ndarray:
    a = render_rgba[..., 3:4].astype(np.float32)
    mixed = a * render_rgba[..., :3] * 255.0 + (1.0 - a) * bg.astype(np.float32)
    # With a = 0 this is exactly the photo's value (0 * x + 1 * bg in float32).
    return np.clip(np.rint(mixed), 0, 255).astype(np.uint8)


def read_original(path: Path, size: tuple[int, int]) -> np.ndarray:
    """The original frame as (H, W, 3) uint8 at ``size`` (width, height): output.size
    resamples it with Lanczos. Raises what PIL raises for a missing or unreadable file."""
    with Image.open(path) as src:
        im = src.convert("RGB")
        if im.size != size:
            im = im.resize(size, Image.Resampling.LANCZOS)
        return np.asarray(im)


def resized(frame: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A decoded (H, W, 3) uint8 frame (a video's) at ``size``, resampled as read_original does."""
    if (frame.shape[1], frame.shape[0]) == tuple(size):
        return frame
    return np.asarray(Image.fromarray(frame).resize(size, Image.Resampling.LANCZOS))


def write_augmented(original: np.ndarray, layer: np.ndarray, dest: Path, quality: int) -> None:
    """The uint8 layer over the original (already at the layer's size), written as a JPEG
    of output.jpeg_quality."""
    Image.fromarray(alpha_over(original, layer)).save(dest, format="JPEG", quality=quality)


def write_layer(layer: np.ndarray, dest: Path) -> None:
    """A uint8 straight-alpha layer as an RGBA PNG."""
    Image.fromarray(layer, mode="RGBA").save(dest, format="PNG")
