"""Alpha-over of a straight-alpha render onto the original photo (dissertation 4.5)."""

from __future__ import annotations

import numpy as np


def alpha_over(background: np.ndarray, render_rgba: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 photo, (H, W, 4) float straight-alpha render -> (H, W, 3) uint8.

    Where alpha is 0 the photo's pixel is returned bit for bit; elsewhere
    out = a * rgb + (1 - a) * photo, rounded.
    """
    bg = np.asarray(background)
    if bg.shape[:2] != render_rgba.shape[:2]:
        raise ValueError(
            f"render is {render_rgba.shape[1]}x{render_rgba.shape[0]} but the frame is {bg.shape[1]}x{bg.shape[0]}"
        )
    if bg.dtype != np.uint8:
        return _mix(bg, render_rgba)
    # Only the rows and columns the blanket reaches are mixed, as blending the whole frame
    # dominates the composite's time at full size; the rest is the photo, copied.
    alpha = render_rgba[..., 3]
    rows, cols = np.flatnonzero(alpha.any(axis=1)), np.flatnonzero(alpha.any(axis=0))
    out = np.array(bg, dtype=np.uint8, order="C")
    if rows.size:
        box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
        out[box] = _mix(bg[box], render_rgba[box])
    return out


def _mix(bg: np.ndarray, render_rgba: np.ndarray) -> np.ndarray:
    a = render_rgba[..., 3:4].astype(np.float32)
    mixed = a * render_rgba[..., :3] * 255.0 + (1.0 - a) * bg.astype(np.float32)
    # With a = 0 this is exactly the photo's value (0 * x + 1 * bg in float32).
    return np.clip(np.rint(mixed), 0, 255).astype(np.uint8)
