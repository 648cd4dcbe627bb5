"""The labels' per-body depth maps: numpy's rasteriser (mesh.raster) against OpenGL's
(raster.depth), one after the other on one posed anny body.

    .venv/bin/python benchmarks/label_depth.py [--sizes 192x320,1080x1920]

Prints seconds each, their ratio, the pixels whose coverage differs and the depth
difference where both cover (99.9th percentile and maximum).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from blanketgen.body.anny_model import AnnyBody
from blanketgen.camera import Intrinsics, world_to_camera
from blanketgen.mesh.raster import rasterize_depth
from blanketgen.raster.renderer import RasterRenderer
from blanketgen.runner.demo import knee_bend_poses, look_at


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="192x320,1080x1920", help="comma-separated WxH")
    args = ap.parse_args()
    body = AnnyBody().pose(knee_bend_poses(32)[10:11], np.zeros(10), None, root_world=np.zeros((1, 3)))
    E = look_at(np.array([0.0, 2.3, 0.45]), np.zeros(3), np.array([0.0, 0.0, 1.0]))
    v = world_to_camera(body.vertices[0], E)
    gl = RasterRenderer()
    print(
        f"{'size':>10s} {'numpy s':>8s} {'GL s':>7s} {'ratio':>6s} {'coverage differs':>18s} {'p99.9 m':>9s} {'max m':>9s}"
    )
    for size in args.sizes.split(","):
        W, H = (int(x) for x in size.split("x"))
        K = Intrinsics(1.05 * H, 1.05 * H, (W - 1) / 2, (H - 1) / 2, W, H)
        t = time.perf_counter()
        a = rasterize_depth(v, body.faces, K)
        ta = time.perf_counter() - t
        gl.depth_maps(K, [(v, body.faces)])  # the first call compiles the shaders
        t = time.perf_counter()
        (b,) = gl.depth_maps(K, [(v, body.faces)])
        tb = time.perf_counter() - t
        ca, cb = np.isfinite(a), np.isfinite(b)
        both = ca & cb
        d = np.abs(a[both] - b[both])
        print(
            f"{size:>10s} {ta:8.3f} {tb:7.3f} {ta / tb:6.1f} {f'{(ca != cb).sum()} of {ca.sum()}':>18s} "
            f"{np.percentile(d, 99.9):9.1e} {d.max():9.1e}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
