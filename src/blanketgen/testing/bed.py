"""A synthetic in-bed recording for the annotation tools' tests and the docs' picture: a person
lying on their back under a blanket up to the waist, seen from above, every surface textured so
optical flow can lock on, and the camera drifting by a known sub-pixel motion, so that every
COCO-17 keypoint's true position is known in every frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw
from scipy import ndimage

# COCO-17 on a person lying face up, head at the top of the image (their left on the image's
# right), as fractions of the frame's width and height.
LYING = np.array(
    [
        [0.500, 0.165],  # nose
        [0.535, 0.145],  # left eye
        [0.465, 0.145],  # right eye
        [0.575, 0.160],  # left ear
        [0.425, 0.160],  # right ear
        [0.630, 0.260],  # left shoulder
        [0.370, 0.260],  # right shoulder
        [0.690, 0.400],  # left elbow
        [0.310, 0.400],  # right elbow
        [0.700, 0.530],  # left wrist
        [0.290, 0.520],  # right wrist
        [0.580, 0.550],  # left hip
        [0.420, 0.550],  # right hip
        [0.590, 0.730],  # left knee
        [0.410, 0.730],  # right knee
        [0.600, 0.900],  # left ankle
        [0.400, 0.900],  # right ankle
    ]
)
COVERED = (11, 12, 13, 14, 15, 16)  # hips, knees, ankles: under the blanket
MARGIN = 40  # px of scene around the first frame, room for the camera's drift


def _noise(rng: np.random.Generator, shape: tuple[int, int], blob_px: float = 4.0) -> np.ndarray:
    """Smooth random texture in [0, 1] with blobs of about ``blob_px``: what Lucas-Kanade tracks."""
    small = rng.uniform(0, 1, (int(shape[0] / blob_px) + 2, int(shape[1] / blob_px) + 2))
    big = ndimage.zoom(small, blob_px, order=3)[: shape[0], : shape[1]]
    big = ndimage.gaussian_filter(big, 1.0)
    return (big - big.min()) / (np.ptp(big) + 1e-9)


def bed_scene(size: tuple[int, int], seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The scene a frame of ``size`` (width, height) is cut from, MARGIN px wider on every side
    -> RGB float (H + 2M, W + 2M, 3) in [0, 255], keypoints (17, 2) in its px."""
    w, h = size
    cw, ch = w + 2 * MARGIN, h + 2 * MARGIN
    kp = LYING * (w, h) + MARGIN
    img = Image.new("RGB", (cw, ch), (72, 62, 56))  # the floor
    d = ImageDraw.Draw(img)
    m = MARGIN

    def box(x0: float, y0: float, x1: float, y1: float) -> list[float]:
        return [m + x0 * w, m + y0 * h, m + x1 * w, m + y1 * h]

    d.rounded_rectangle(box(0.10, 0.02, 0.90, 0.99), radius=int(0.03 * w), fill=(214, 214, 222))  # the sheet
    d.ellipse(box(0.28, 0.05, 0.72, 0.24), fill=(236, 236, 242))  # the pillow
    limb = max(3, int(0.05 * w))
    legs = [(11, 13), (13, 15), (12, 14), (14, 16)]
    for a, b in legs:
        d.line([tuple(kp[a]), tuple(kp[b])], fill=(60, 70, 112), width=limb + 4)
    torso = [tuple(kp[i]) for i in (5, 6, 12, 11)]
    d.polygon(torso, fill=(168, 72, 62))
    # The blanket, from just above the hips to past the feet, with a wavy top edge.
    top = [(m + x * w, m + (0.50 + 0.012 * np.sin(x * 40)) * h) for x in np.linspace(0.14, 0.86, 25)]
    d.polygon([*top, (m + 0.87 * w, m + 0.97 * h), (m + 0.13 * w, m + 0.97 * h)], fill=(64, 104, 166))
    for a, b in [(5, 7), (7, 9), (6, 8), (8, 10)]:  # the arms lie on the blanket
        d.line([tuple(kp[a]), tuple(kp[b])], fill=(168, 72, 62) if a in (5, 6) else (226, 182, 150), width=limb)
    for k in (7, 8, 9, 10):
        r = limb / 2
        d.ellipse([kp[k, 0] - r, kp[k, 1] - r, kp[k, 0] + r, kp[k, 1] + r], fill=(226, 182, 150))
    d.ellipse(box(0.415, 0.085, 0.585, 0.225), fill=(226, 182, 150))  # the head
    d.chord(box(0.415, 0.075, 0.585, 0.20), 180, 360, fill=(70, 48, 36))  # hair
    for k in (1, 2):
        d.ellipse([kp[k, 0] - 2, kp[k, 1] - 1.5, kp[k, 0] + 2, kp[k, 1] + 1.5], fill=(40, 30, 30))
    rgb = np.asarray(img, np.float64)
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:ch, 0:cw]
    folds = 1.0 + 0.10 * np.sin(xx / 6.0 + 0.4 * np.sin(yy / 17.0))  # the blanket's folds
    blue = (rgb[..., 2] > 150) & (rgb[..., 0] < 80)
    rgb[blue] *= folds[blue, None]
    rgb *= (0.78 + 0.44 * _noise(rng, (ch, cw)))[..., None]
    return np.clip(ndimage.gaussian_filter(rgb, (0.7, 0.7, 0)), 0, 255), kp


def write_bed_recording(
    folder: Path,
    frames: int = 12,
    size: tuple[int, int] = (240, 320),
    drift: tuple[float, float] = (0.8, -0.5),
    seed: int = 0,
) -> np.ndarray:
    """PNG frames ``frame_00000.png``... of the scene with the camera moving ``drift`` px a frame
    (x, y) -> the true keypoints (frames, 17, 2) in each frame's px."""
    scene, kp = bed_scene(size, seed)
    w, h = size
    folder.mkdir(parents=True, exist_ok=True)
    truth = np.empty((frames, len(kp), 2))
    coeffs = [ndimage.spline_filter(scene[..., c], order=3) for c in range(3)]  # once, not per frame
    for f in range(frames):
        off = np.array([MARGIN + f * drift[0], MARGIN + f * drift[1]])
        shift = (-f * drift[1], -f * drift[0])
        crop = np.stack([ndimage.shift(c, shift, order=3, prefilter=False, mode="mirror") for c in coeffs], axis=-1)[
            MARGIN : MARGIN + h, MARGIN : MARGIN + w
        ]
        Image.fromarray(np.clip(crop, 0, 255).round().astype(np.uint8)).save(folder / f"frame_{f:05d}.png")
        truth[f] = kp - off
    return truth
