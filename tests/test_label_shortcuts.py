"""The composite's and the labels' shortcuts give the whole computation's result: the blend
over the blanket's rows and columns only, the owner map one depth map at a time, and the
blanket rays cast only where blanket shows, at the triangles they can cross. Each is
checked against the whole computation written out here, on inputs with the awkward cases
(ties, empty pixels, a blanket partly behind the camera, joints outside the image)."""

import numpy as np

from blanketgen.annotate.visibility import hidden_by_blanket, projected_near
from blanketgen.camera import Intrinsics, project
from blanketgen.composite import alpha_over
from blanketgen.mesh.grid import grid, quads_to_triangles
from blanketgen.mesh.raster import owner_map


def test_alpha_over_blends_the_blanket_s_box_and_copies_the_photo_elsewhere():
    rng = np.random.default_rng(1)
    photo = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    rgba = np.zeros((60, 80, 4), np.float32)
    rgba[12:40, 30:71] = rng.random((28, 41, 4), dtype=np.float32)
    rgba[20:25, 40:50, 3] = 0.0  # holes inside the box stay the photo too
    a = rgba[..., 3:4]
    whole = np.clip(np.rint(a * rgba[..., :3] * 255.0 + (1.0 - a) * photo.astype(np.float32)), 0, 255).astype(np.uint8)
    out = alpha_over(photo, rgba)
    assert out.dtype == np.uint8 and (out == whole).all()
    assert (out[rgba[..., 3] == 0] == photo[rgba[..., 3] == 0]).all()
    assert (alpha_over(photo, np.zeros_like(rgba)) == photo).all()
    assert alpha_over(photo, np.zeros_like(rgba)) is not photo  # a new image, never the caller's


def test_owner_map_is_the_argmin_of_the_depth_maps_with_ties_to_the_first():
    rng = np.random.default_rng(2)
    maps = [
        np.where(rng.random((40, 50)) < 0.5, rng.integers(1, 4, (40, 50)).astype(np.float32), np.inf) for _ in range(3)
    ]
    for k in (1, 2, 3):
        stack = np.stack(maps[:k])
        first = np.argmin(stack, axis=0)  # ties (integer depths: many) to the lowest index
        nearest = stack.min(axis=0)
        owner, got = owner_map(maps[:k])
        assert (got == nearest).all()
        assert (owner == np.where(np.isfinite(nearest), first, -1)).all()
        assert (owner == -1).any() and (owner >= 0).any()


def test_blanket_rays_cast_at_the_triangles_near_them_find_what_all_triangles_give():
    K = Intrinsics(60.0, 60.0, 40.0, 30.0, 80, 60)
    rng = np.random.default_rng(3)
    v, q = grid((1.6, 1.2), 24)
    tri = quads_to_triangles(q)
    for trial in range(4):
        blanket = v + [0.0, 0.0, 2.0]  # a sheet 2 m in front of the camera
        blanket[:, 2] += 0.2 * np.sin(3 * blanket[:, 0] + trial) + rng.normal(0, 0.02, len(blanket))
        if trial == 3:
            blanket[:20, 2] = -0.5  # some of it behind the camera
        joints = np.column_stack([rng.uniform(-1.2, 1.2, 40), rng.uniform(-0.9, 0.9, 40), rng.uniform(0.5, 3.0, 40)])
        alpha = (rng.random((60, 80)) < 0.7).astype(np.float32)
        hidden, in_image = hidden_by_blanket(joints, blanket, tri, alpha, K)
        # The whole computation: every ray against every triangle (Möller-Trumbore written out).
        a, b, c = (blanket[tri][:, k] for k in range(3))
        e1, e2 = b - a, c - a
        want = np.zeros(len(joints), bool)
        uv = np.rint(project(joints, K)).astype(int)
        for r, d in enumerate(joints):
            p = np.cross(d, e2)
            det = (e1 * p).sum(1)
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / det
                u = (-a * p).sum(1) * inv
                qq = np.cross(-a, e1)
                w = (qq @ d) * inv
                t = (e2 * qq).sum(1) * inv
            hit = (np.abs(det) > 1e-12) & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 1e-12) & (t < 1.0 - 1e-9)
            inside = d[2] > 0 and 0 <= uv[r, 0] < 80 and 0 <= uv[r, 1] < 60
            want[r] = bool(hit.any()) and inside and alpha[uv[r, 1], uv[r, 0]] > 0.5
        assert (hidden == want).all(), (trial, np.flatnonzero(hidden != want))
        assert want.any() and (~want & in_image).any()
    front, _ = projected_near(blanket, tri, joints[:1], K)  # the last trial's: part of it behind the camera
    assert (front == (blanket[tri][..., 2] > 1e-3).all(axis=1)).all() and not front.all()


def test_a_blanket_triangle_reaching_behind_the_camera_still_hides_the_joint_behind_it():
    """Its corner behind the camera projects to the wrong side, so its image box misses the
    joint's pixel; the ray meets it all the same (at z = 0.25 m), and it must count."""
    K = Intrinsics(60.0, 60.0, 40.0, 30.0, 80, 60)
    blanket = np.array([[-0.5, -0.5, 1.0], [0.5, -0.5, 1.0], [0.0, 0.5, -0.5]])
    hidden, in_image = hidden_by_blanket(
        np.array([[0.0, 0.0, 1.0]]), blanket, np.array([[0, 1, 2]]), np.ones((60, 80), np.float32), K
    )
    assert in_image[0] and hidden[0]
