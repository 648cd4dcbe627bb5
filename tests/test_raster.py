"""The raster renderer without Blender: camera, holdouts, straight alpha, subdivision."""

import numpy as np
import pytest

from blanketgen.camera import Intrinsics, project, world_to_camera
from blanketgen.composite import alpha_over
from blanketgen.config import BlanketGenConfig
from blanketgen.mesh.grid import grid
from blanketgen.mesh.subdivision import grid_size, grid_triangles, subdivide_grid
from blanketgen.render.base import BlanketLook, RenderFrame, RenderJob
from blanketgen.runner.demo import look_at
from blanketgen.scene.placement import Frame3, ScenePlan

moderngl = pytest.importorskip("moderngl")  # the 'raster' extra; make test installs it


@pytest.fixture(scope="module")
def raster():
    from blanketgen.raster.renderer import RasterRenderer

    return RasterRenderer()


def _far_bed(n):
    return ScenePlan(
        n,
        Frame3(50 * n, np.stack([np.cross(n, [1.0, 0, 0]), [1.0, 0, 0], n])),
        (0.2, 0.2),
        0.1,
        np.zeros((0, 3)),
        np.zeros((0, 4), int),
    )


def _patch(E, centre, size=0.15, quads=2):
    local, q = grid((size, size), quads)
    n = E[2, :3]
    return Frame3(centre, np.stack([E[0, :3], E[1, :3], n])).to_world(local), q, n


def test_a_point_rendered_lands_where_our_camera_projects_it(raster):
    K = Intrinsics(70.0, 70.0, 37.3, 21.8, 64, 48)  # principal point off centre
    E = look_at(np.array([0.3, 0.2, -2.0]), np.zeros(3), np.array([0.0, 1.0, 0.0]))
    centre = np.array([0.12, -0.05, 0.1])
    patch, quads, n = _patch(E, centre)
    cfg = BlanketGenConfig().with_overrides(**{"render.subdivision_levels": 0})
    job = RenderJob(K, [], _far_bed(n), (BlanketLook(0, quads, (1.0, 1.0, 1.0)),), cfg.render, "blanket")
    (rgba,) = raster.render(job, [RenderFrame(E, [], [patch])])
    a = rgba[..., 3]
    assert rgba.shape == (48, 64, 4) and rgba.dtype == np.float32
    assert a.max() > 0.99 and 0 < (a > 0).sum() < 150
    ys, xs = np.mgrid[: a.shape[0], : a.shape[1]]
    uv = np.array([(a * xs).sum() / a.sum(), (a * ys).sum() / a.sum()])
    expected = project(world_to_camera(centre, E), K)
    assert np.abs(uv - expected).max() < 0.25, (uv, expected)
    # The patch's area in pixels is its projected area: edges anti-aliased, not dilated.
    side_px = 70.0 * 0.15 / float(world_to_camera(centre, E)[2])
    assert a.sum() == pytest.approx(side_px**2, rel=0.05)


def test_a_body_in_front_is_an_exact_holdout_and_alpha_is_straight(raster):
    """A square body in front of half the blanket: alpha 0 there, 1 elsewhere on the
    blanket; compositing changes the photo only where alpha > 0."""
    K = Intrinsics(80.0, 80.0, 31.5, 31.5, 64, 64)
    E = look_at(np.array([0.0, 0.0, -2.0]), np.zeros(3), np.array([0.0, 1.0, 0.0]))
    blanket, quads, n = _patch(E, np.zeros(3), size=0.77, quads=4)  # edges part-way across pixels
    body, body_q, _ = _patch(E, np.array([0.0, 0.0, -0.3]), size=0.8, quads=1)
    body = body + np.array([0.4, 0.0, 0.0])  # covers the +x half of the blanket
    tri = np.concatenate([body_q[:, [0, 1, 2]], body_q[:, [0, 2, 3]]])
    cfg = BlanketGenConfig().with_overrides(**{"render.subdivision_levels": 0})
    job = RenderJob(K, [tri], _far_bed(n), (BlanketLook(0, quads, (0.2, 0.6, 0.9)),), cfg.render, "blanket")
    (rgba,) = raster.render(job, [RenderFrame(E, [body], [blanket])])
    a = rgba[..., 3]
    uv = project(world_to_camera(body, E), K)
    ys, xs = np.mgrid[:64, :64]
    inside_body = (
        (xs >= np.ceil(uv[:, 0].min()) + 1)
        & (xs <= np.floor(uv[:, 0].max()) - 1)
        & (ys >= np.ceil(uv[:, 1].min()) + 1)
        & (ys <= np.floor(uv[:, 1].max()) - 1)
    )
    bl = project(world_to_camera(blanket, E), K)
    inside_blanket = (
        (xs >= bl[:, 0].min() + 1)
        & (xs <= bl[:, 0].max() - 1)
        & (ys >= bl[:, 1].min() + 1)
        & (ys <= bl[:, 1].max() - 1)
    )
    assert (inside_body & inside_blanket).sum() > 100
    assert (a[inside_body & inside_blanket] == 0).all()
    assert (a[inside_blanket & ~inside_body & (xs < uv[:, 0].min() - 1)] == 1).all()
    # Straight alpha: an edge pixel has the blanket's colour, not a darkened one.
    edge = (a > 0.2) & (a < 0.8)
    assert edge.any()
    inner = rgba[inside_blanket & ~inside_body & (xs < uv[:, 0].min() - 1)][:, :3].mean(0)
    assert np.abs(rgba[edge][:, :3].mean(0) - inner).max() < 0.1
    photo = np.random.default_rng(0).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    out = alpha_over(photo, rgba)
    changed = np.any(out != photo, axis=-1)
    assert not changed[a == 0].any() and changed[a > 0.5].mean() > 0.95


def test_subdivision_keeps_corners_and_smooths_a_zigzag():
    v, _ = grid((1.0, 1.0), 4)
    v[:, 2] = np.where(np.arange(len(v)) % 2 == 0, 0.1, -0.1)
    s = subdivide_grid(v, 4, 2)
    assert s.shape == (17 * 17, 3)
    corners = [0, 4, 20, 24]
    assert np.allclose(s[[0, 16, 17 * 16, 17 * 17 - 1]], v[corners])
    assert np.abs(np.delete(s[:, 2], [0, 16, 17 * 16, 17 * 17 - 1])).max() < 0.06  # smoother than the control grid
    # A tilted plane stays that plane, and the refined points come in grid()'s order.
    flat, _ = grid((1.0, 1.0), 3)
    flat[:, 2] = 0.3 * flat[:, 0] - 0.2 * flat[:, 1] + 0.1
    fine = subdivide_grid(flat, 3, 1)
    assert np.allclose(fine[:, :2], grid((1.0, 1.0), 6)[0][:, :2])
    assert np.allclose(fine[:, 2], 0.3 * fine[:, 0] - 0.2 * fine[:, 1] + 0.1)
    assert grid_triangles(2).shape == (8, 3) and grid_size(16) == 3
    with pytest.raises(ValueError, match="no square grid"):
        grid_size(15)


def test_asking_for_an_egl_device_that_is_not_there_is_a_device_error():
    from blanketgen.device import DeviceError
    from blanketgen.raster.renderer import RasterRenderer

    with pytest.raises(DeviceError, match="--device cuda:7"):
        RasterRenderer("cuda:7")


def test_gl_depth_maps_are_the_numpy_rasteriser_s_to_float32(raster, anny_body):
    """The labels' depth maps drawn by OpenGL (raster.depth) against mesh.raster's numpy
    z-buffer on a posed body at a size where the two can be compared pixel by pixel: the
    same pixels covered (but for centres on an edge) and the same depths there."""
    from blanketgen.mesh.raster import rasterize_depth

    body = anny_body.pose(np.zeros((1, 72)), np.zeros(10), None, root_world=np.zeros((1, 3)))
    E = look_at(np.array([0.3, 0.4, 2.2]), np.array([0.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    K = Intrinsics(300.0, 300.0, 95.3, 160.8, 192, 320)  # principal point off centre
    v = world_to_camera(body.vertices[0], E)
    a = rasterize_depth(v, body.faces, K)
    b, empty = raster.depth_maps(K, [(v, body.faces), (v[:0], body.faces[:0])])
    assert np.isinf(empty).all()
    ca, cb = np.isfinite(a), np.isfinite(b)
    assert 0.05 < ca.mean() < 0.6  # the body fills part of the frame
    assert (ca != cb).sum() <= 0.002 * ca.sum(), f"{(ca != cb).sum()} of {ca.sum()} pixels differ in coverage"
    both = ca & cb
    d = np.abs(a[both] - b[both])
    assert np.percentile(d, 99.9) < 1e-5, np.percentile(d, 99.9)  # float32 at ~2 m
    # A centre on the edge between a nearer and a farther triangle may take either (here and on
    # the demo's body at 1080 x 1920: 1 pixel in 10^4-10^5, up to 8 mm).
    assert (d > 1e-4).sum() <= 0.001 * both.sum(), f"{(d > 1e-4).sum()} pixels differ by more than 0.1 mm"


def test_grid_normals_are_the_scattered_vertex_normals_and_a_plane_s_normal():
    from blanketgen.mesh.normals import grid_normals, vertex_normals

    v, _ = grid((1.0, 1.0), 6)
    v[:, 2] = np.random.default_rng(1).normal(0.0, 0.05, len(v))
    assert np.allclose(grid_normals(v, 6), vertex_normals(v, grid_triangles(6)), atol=1e-12)
    flat, _ = grid((1.0, 1.0), 3)
    flat[:, 2] = 0.3 * flat[:, 0] - 0.2 * flat[:, 1]
    plane = np.array([-0.3, 0.2, 1.0]) / np.linalg.norm([-0.3, 0.2, 1.0])
    assert np.allclose(np.abs(grid_normals(flat, 3) @ plane), 1.0)


def test_the_subdivision_level_follows_the_cells_size_on_screen(raster):
    """A far blanket's cells are small on screen: fewer levels than a near one's, never
    more than render.subdivision_levels, never 0; render.raster_cell_px 0 keeps the config's level."""
    from blanketgen.raster.renderer import _levels

    K = Intrinsics(1000.0, 1000.0, 500.0, 500.0, 1000, 1000)
    E = look_at(np.array([0.0, 0.0, -1.0]), np.zeros(3), np.array([0.0, 1.0, 0.0]))
    patch, _, _ = _patch(E, np.zeros(3), size=0.8, quads=20)  # 40 mm cells, 1 m away: 40 px
    rc = BlanketGenConfig().with_overrides(**{"render.subdivision_levels": 4, "render.raster_cell_px": 10.0}).render
    assert _levels(K, E, patch, 20, rc) == 2  # 40 px -> 20 -> 10
    assert _levels(K, E, patch + 9.0 * E[2, :3], 20, rc) == 1  # 10 m away: 4 px cells
    assert _levels(K, E, patch, 20, rc.model_copy(update={"raster_cell_px": 1.0})) == 4
    assert _levels(K, E, patch, 20, rc.model_copy(update={"raster_cell_px": 0.0})) == 4


def test_a_blanket_past_the_frame_edge_fills_it_to_the_edge(raster):
    """The blanket's box is clipped to the frame: the columns at the border are covered."""
    K = Intrinsics(80.0, 80.0, 31.5, 31.5, 64, 64)
    E = look_at(np.array([0.0, 0.0, -2.0]), np.zeros(3), np.array([0.0, 1.0, 0.0]))
    blanket, quads, n = _patch(E, np.array([0.8, 0.0, 0.0]), size=1.0, quads=4)
    job = RenderJob(K, [], _far_bed(n), (BlanketLook(0, quads, (0.2, 0.6, 0.9)),), BlanketGenConfig().render, "blanket")
    (rgba,) = raster.render(job, [RenderFrame(E, [], [blanket])])
    a = rgba[..., 3]
    assert (a[20:44, 50:] == 1.0).all() and (a[:, :30] == 0.0).all() and (rgba[a == 0.0] == 0.0).all()
