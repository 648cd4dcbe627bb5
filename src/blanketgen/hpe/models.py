"""What ``blanketgen baseline`` runs: a pose model as a function of an image and a person's
bbox, and the crop every model is given.

A model is ``f(rgb (H, W, 3) uint8, bbox (x, y, w, h) px) -> (17, 3) [x, y, score]`` in
image pixels (COCO-17 order), or ``None`` when it finds nobody. Models are the
``blanketgen.pose_models`` entry points (``blazepose`` is built in); ``MODULE:FUNC`` names
any other such function (or a zero-argument factory returning one, when FUNC ends in ``()``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

PoseModel = Callable[[np.ndarray, tuple[float, float, float, float]], "np.ndarray | None"]
CROP_SCALE = 1.25  # the bbox enlarged around its centre, as top-down HPE models are fed


def crop(
    rgb: np.ndarray, bbox: tuple[float, float, float, float], scale: float = CROP_SCALE
) -> tuple[np.ndarray, np.ndarray]:
    """The square crop of side ``scale`` x the bbox's longer side around its centre, padded
    with black where it leaves the image -> (crop, its top-left corner in image px)."""
    x, y, w, h = bbox
    side = max(int(np.ceil(scale * max(w, h))), 2)
    x0, y0 = round(x + w / 2 - side / 2), round(y + h / 2 - side / 2)
    out = np.zeros((side, side, 3), dtype=np.uint8)
    H, W = rgb.shape[:2]
    sx0, sy0, sx1, sy1 = max(x0, 0), max(y0, 0), min(x0 + side, W), min(y0 + side, H)
    if sx1 > sx0 and sy1 > sy0:
        out[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = rgb[sy0:sy1, sx0:sx1]
    return out, np.array([x0, y0], dtype=np.float64)


def blazepose() -> PoseModel:
    """BlazePose on each person's crop (hpe.blazepose)."""
    from blanketgen.extras import require
    from blanketgen.hpe.blazepose import BlazePose

    require("hpe", "--model blazepose")
    net = BlazePose()

    def run(rgb: np.ndarray, bbox: tuple[float, float, float, float]) -> np.ndarray | None:
        patch, corner = crop(rgb, bbox)
        kp = net(patch)
        if kp is None:
            return None
        kp[:, :2] += corner
        return kp

    return run


def load_model(spec: str) -> PoseModel:
    """A ``blanketgen.pose_models`` entry point (a zero-argument factory returning a PoseModel;
    blanketgen.plugins), or ``MODULE:FUNC`` (``MODULE:FACTORY()``) -> a PoseModel."""
    from blanketgen.plugins import allowed, load, registered

    factory = spec in registered("pose_models") or spec.endswith("()")
    if spec not in registered("pose_models") and ":" not in spec:
        raise ValueError(
            f"--model {spec}: allowed {allowed('pose_models')}, or MODULE:FUNC (a function of an RGB image and a bbox)"
        )
    obj = load("pose_models", spec.removesuffix("()"), f"--model {spec}")
    model = obj() if factory else obj
    if not callable(model):
        raise TypeError(f"--model {spec}: {type(model).__name__} is not callable")
    return model
