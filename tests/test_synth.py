"""`blanketgen synth`: the Kinect's geometry, participants and plans, and a tiny run end to
end (feet stretched under a full and a half-pulled blanket, and without) read back through the labels."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from blanketgen.camera import project, world_to_camera
from blanketgen.cli import main
from blanketgen.datasets.pw3d import read_sequence
from blanketgen.study.protocol import plan, write_plan
from blanketgen.synth import kinect
from blanketgen.synth.blankets import PRESETS
from blanketgen.synth.recordings import balanced, from_plan, parse_movements
from blanketgen.synth.subjects import sample_participants, split_of


def test_the_kinect_cameras_have_the_published_fields_of_view_and_look_down_on_the_bed():
    for K, fov in (
        (kinect.color_intrinsics(), kinect.COLOR_FOV_DEG),
        (kinect.depth_intrinsics(), kinect.DEPTH_FOV_DEG),
    ):
        # The image edges' rays, measured back through the intrinsics.
        h = 2 * np.degrees(np.arctan(K.width / 2 / K.fx))
        v = 2 * np.degrees(np.arctan(K.height / 2 / K.fy))
        assert (h, v) == pytest.approx(fov, abs=1e-9)
    m = kinect.mount(np.zeros(3))
    K = kinect.color_intrinsics((1920, 1080))
    head, feet = np.array([[0.0, 0.0, -0.9]]), np.array([[0.0, 0.0, 0.9]])
    uv_head, uv_feet = (project(world_to_camera(p, m.color), K)[0] for p in (head, feet))
    assert uv_head[0] < K.cx < uv_feet[0] and abs(uv_head[1] - K.cy) < 1  # the bed along the image, head on the left
    centre = project(world_to_camera(np.zeros((1, 3)), m.color), K)[0]
    assert centre == pytest.approx([K.cx, K.cy], abs=1e-6)
    forward_c, forward_d = m.color[2, :3], m.depth[2, :3]  # optical axes in world
    assert forward_c @ [0, -1, 0] == pytest.approx(1.0)
    assert np.degrees(np.arccos(forward_c @ forward_d)) == pytest.approx(kinect.DEPTH_TILT_DEG)
    in_colour = m.color[:3, :3] @ forward_d  # the depth camera's axis seen from the colour camera
    assert in_colour[1] > 0.1 and abs(in_colour[0]) < 1e-9  # tilted downward (image +y), as the hardware


def test_participants_follow_the_documented_distribution_and_splits_never_share_a_person():
    people = sample_participants(2000, seed=1)
    male = np.mean([p.sex == "m" for p in people])
    assert male == pytest.approx(9 / 14, abs=0.03)
    men = [p.height_m for p in people if p.sex == "m"]
    assert np.mean(men) == pytest.approx(1.74, abs=0.01) and max(men) <= 1.74 + 2.5 * 0.07 + 1e-9
    bmi = [p.weight_kg / p.height_m**2 for p in people]
    assert 18 - 0.1 <= min(bmi) and max(bmi) <= 40 + 0.1
    tall = max(people, key=lambda p: p.height_m).skeleton()
    short = min(people, key=lambda p: p.height_m).skeleton()
    assert np.ptp(tall[:, 1]) > np.ptp(short[:, 1])  # the skeleton follows the height
    splits = [split_of(k, 20) for k in range(20)]
    assert splits.count("train") == 14 and splits.count("validation") == 3 and splits.count("test") == 3
    for n in (3, 4, 5):
        assert {split_of(k, n) for k in range(n)} == {"train", "validation", "test"}, n
    recs = balanced(5, [1, 2], ["full"], ["white_light"], (60, 60))
    assert len({r.participant.code for r in recs}) == 2  # two recordings, dealt to two people
    recs = balanced(3, list(range(1, 9)), ["off", "full", "half"], ["white_light"], (60, 60))
    for code in {r.participant.code for r in recs}:  # every person (so every split) gets every position
        assert {r.bip for r in recs if r.participant.code == code} == {"off", "full", "half"}


def test_a_protocol_plan_is_generated_exactly_and_the_blankets_are_five(tmp_path):
    paths = write_plan(plan(2, seed=4), tmp_path / "plan")
    recs = from_plan(paths[0])
    rows = plan(2, seed=4)
    assert len(recs) == len(rows) == 54
    for r, row in zip(recs, rows, strict=True):
        assert (r.participant.code, r.movement, r.bip, r.bpm, r.lighting, r.hand) == (
            row.participant,
            row.movement,
            row.bip,
            row.bpm,
            row.lighting,
            row.hand,
        )
    assert len({p.color for p in PRESETS.values()}) == 5
    assert parse_movements("knee bend,8") == [2, 8]
    with pytest.raises(ValueError, match="--movements"):
        parse_movements("cartwheel")


@pytest.fixture(scope="module")
def tiny_synth(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth")
    cfg = out / "cfg.yaml"
    cfg.write_text("cloth:\n  grid_quads: 24\nschedule:\n  settle_frames: 10\n")
    assert (
        main(
            [
                "synth",
                "--out",
                str(out),
                "--movements",
                "8",
                "--bip",
                "off,full,half",
                "--timings",
                "1",
                "--bpm",
                "120",
                "--size",
                "192x108",
                "--backend",
                "fast",
                "--config",
                str(cfg),
                "--quiet",
            ]
        )
        == 0
    )
    return out


@pytest.mark.slow
def test_the_twin_has_the_augmented_poses_frame_by_frame_and_the_metadata(tiny_synth):
    meta = json.loads((tiny_synth / "recordings.json").read_text())
    assert {m["bip"] for m in meta.values()} == {"off", "full", "half"}
    config = json.loads((tiny_synth / "augmented" / "segments.json").read_text())["config"]
    assert (config["cloth"]["backend"], config["render"]["backend"]) == (
        "newton",
        "raster",
    )  # what --backend fast means
    hyb = json.loads((tiny_synth / "augmented" / "json" / "3DPW_test.json").read_text())
    by_image = {im["id"]: im for im in hyb["images"]}
    checked = 0
    for a in hyb["annotations"]:
        im = by_image[a["image_id"]]
        seq = read_sequence(tiny_synth / "source" / "sequenceFiles" / "test" / f"{im['source_sequence']}.pkl")
        assert seq.scene.protocol["movement"] == 8 and seq.scene.bip in ("full", "half")
        pose, want = np.asarray(a["smpl_param"]["pose"]), seq.subjects[0].poses[im["source_frame"]]
        assert np.allclose(pose[3:], want[3:], atol=1e-6)  # the body's joints as generated
        # HybrIK's root orientation is the camera's view of the world one.
        R = Rotation.from_matrix(seq.cameras.R[im["source_frame"]]) * Rotation.from_rotvec(want[:3])
        assert np.allclose(Rotation.from_rotvec(pose[:3]).as_matrix(), R.as_matrix(), atol=1e-6)
        checked += 1
    assert checked >= 2
    assert not any("off" in im["source_sequence"] for im in hyb["images"])  # BIP off: the twin only
    assert (tiny_synth / "contact_sheet.png").exists()


@pytest.mark.slow
def test_a_half_blanket_covers_the_ankles_not_the_hips_and_a_full_one_all_but_the_head(tiny_synth):
    coco = json.loads((tiny_synth / "augmented" / "json" / "coco_keypoints_test.json").read_text())
    first: dict[str, dict] = {}
    for im in sorted(coco["images"], key=lambda im: im["source_frame"]):
        first.setdefault(im["source_sequence"], im)
    anns = {a["image_id"]: a for a in coco["annotations"]}
    hidden = {name.split("_")[2]: set(anns[im["id"]]["hidden_by_blanket"]) for name, im in first.items()}
    assert {"left_ankle", "right_ankle"} <= hidden["half"]
    assert not {"left_hip", "right_hip"} & hidden["half"]
    assert {"left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle"} <= hidden["full"]
    assert not {"nose", "left_eye", "right_eye"} & hidden["full"]


def _with_scene(tmp_path, scene):
    """The fixture sequence with ``blanketgen_scene`` set to ``scene``: its pickle's path."""
    import pickle

    from blanketgen.datasets.pw3d import write_sequence

    from conftest import write_fixture

    path = write_fixture(tmp_path / "pw3d")
    data = pickle.loads(path.read_bytes(), encoding="latin1")
    data["blanketgen_scene"] = scene
    write_sequence(tmp_path / "pw3d", "train", data)
    return path


def test_a_sequence_s_scene_fields_are_read_and_malformed_ones_refused(tmp_path):
    from blanketgen.datasets.pw3d import DatasetError
    from blanketgen.datasets.scene_spec import SceneSpec

    scene = {
        "bip": "half",
        "cloth": {"mass_per_area_kg_m2": 40.0},
        "blanket_color": [0.1, 0.2, 0.3],
        "synthetic": True,
        "movement": 8,
        "participant": {"code": "SY01"},
    }
    got = read_sequence(_with_scene(tmp_path, scene)).scene
    assert got == SceneSpec(
        synthetic=True,
        bip="half",
        blanket_color=(0.1, 0.2, 0.3),
        cloth={"mass_per_area_kg_m2": 40.0},
        protocol={"bip": "half", "movement": 8, "participant": {"code": "SY01"}},
    )
    assert read_sequence(_with_scene(tmp_path, None)).scene is None  # 3DPW's own files have none
    for bad, field in (
        ({"bip": np.zeros(3)}, "blanketgen_scene"),
        ({"bip": "sideways"}, "'bip'"),
        ({"blanket_colour": [0, 0, 0]}, "'blanket_colour'"),
        ({"blanket_color": [0.1, 0.2]}, "'blanket_color'"),
        ({"cloth": {"mass_per_area_kg_m2": -1.0}}, "'cloth'"),
        ({"qc": {"no_such_field": 1}}, "'qc'"),
    ):
        path = _with_scene(tmp_path, bad)
        with pytest.raises(DatasetError) as err:
            read_sequence(path)
        msg = str(err.value)
        assert "\n" not in msg and msg.startswith(f"{path}: ") and field in msg, msg


def test_a_pillow_is_a_closed_outward_cushion_of_the_size_asked():
    from collections import Counter

    from blanketgen.mesh.inside import winding_number
    from blanketgen.scene.props import pillow

    centre, along, up = np.array([0.1, 0.0, -0.7]), np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])
    p = pillow(centre, along, up, (0.35, 0.6, 0.1))
    edges = Counter(tuple(sorted(e)) for t in p.triangles.tolist() for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])))
    assert set(edges.values()) == {2}  # closed: every edge between two triangles
    lo, hi = p.vertices.min(0), p.vertices.max(0)
    assert np.allclose(hi - lo, [0.6, 0.1, 0.35]) and np.allclose(
        lo[1], 0.0
    )  # across x, up y, along z; on the mattress
    # Off the mesh's grid lines: a ray along an edge is the crossing count's degenerate case.
    probe = centre + np.array([[0.013, 0.05, 0.007], [0.013, 0.12, 0.007], [0.35, 0.02, 0.007], [0.013, 0.05, -0.15]])
    assert winding_number(probe, p.vertices, p.triangles).tolist() == [1, 0, 0, 1]  # outward: +1 inside
    with pytest.raises(ValueError, match="size"):
        pillow(centre, along, up, (0.35, 0.0, 0.1))


def test_a_malformed_pillow_or_bed_in_a_sequence_is_a_one_line_error_naming_it(tmp_path):
    from types import SimpleNamespace

    from blanketgen.datasets.pw3d import DatasetError
    from blanketgen.runner.scene import world_bed, world_props

    flat = {"centre": [0, 0, 0], "head_axis": [0, 0, -1], "down": [0, -1, 0], "size": [2.0, 0.9], "thickness": 0.15}
    good = {"centre": [0, 0, -0.7], "size": [0.35, 0.6, 0.1]}
    ctx = SimpleNamespace(seq=read_sequence(_with_scene(tmp_path, {"bed": flat, "pillow": good})))
    (cushion,) = world_props(ctx)
    assert cushion.name == "pillow" and np.allclose(cushion.vertices.max(0) - cushion.vertices.min(0), [0.6, 0.1, 0.35])
    frame, size, thickness = world_bed(ctx)
    assert (
        size == (2.0, 0.9) and thickness == 0.15 and np.allclose(frame.axes[1], [1, 0, 0])
    )  # down x head: the bed width axis
    cases = [
        ({"bed": flat, "pillow": spec}, "'pillow' is malformed")
        for spec in (
            {"centre": [0, 0], "size": [0.35, 0.6, 0.1]},
            {"size": [0.35, 0.6, 0.1]},
            {"centre": [0, 0, 0], "size": [0.3, -1, 0.1]},
        )
    ]
    cases.append(({"pillow": good}, "'pillow' is malformed (has no 'bed' to lay it on)"))
    cases += [
        ({"bed": broken}, "'bed' is malformed")
        for broken in (
            {**flat, "down": [0, 0, -1]},
            {k: v for k, v in flat.items() if k != "size"},
            {**flat, "centre": [0, 0]},
        )
    ]
    for scene, what in cases:
        path = _with_scene(tmp_path, scene)
        with pytest.raises(DatasetError) as err:
            read_sequence(path)
        assert str(err.value).startswith(f"{path}: blanketgen_scene {what}") and "\n" not in str(err.value), str(
            err.value
        )


@pytest.mark.slow
def test_the_pillow_lies_under_the_first_frame_s_head_and_the_depth_camera_sees_it(tiny_synth, anny_body):
    from PIL import Image

    from blanketgen.camera import camera_center

    for pkl in sorted((tiny_synth / "source" / "sequenceFiles" / "test").glob("*.pkl")):
        seq = read_sequence(pkl)
        spec, bed = seq.scene.pillow, seq.scene.bed
        u = np.array(bed.head_axis)
        w = np.cross(np.array(bed.down), u)
        head = seq.subjects[0].joints_world[0, 15]
        along, across = (head - spec.centre) @ u, (head - spec.centre) @ w
        assert abs(along) < spec.size[0] / 2 and abs(across) < spec.size[1] / 2, pkl.name  # the head is on it
        assert 0.05 <= spec.size[2] <= 0.12
        if seq.scene.bip == "off":
            continue
        video = next((tiny_synth / "augmented" / "depth" / "test" / seq.name).iterdir())
        depth = np.asarray(Image.open(min(video.glob("depth_*.png")))).astype(float) / 1000.0
        E, K = kinect.mount(np.zeros(3)).depth, kinect.depth_intrinsics()
        # The pillow's top beside the head, 20 cm across from its middle: raised above the mattress plane (y = 0).
        point = np.array(spec.centre) + 0.2 * w + np.array([0.0, 0.5 * spec.size[2], 0.0])
        x, y = np.round(project(world_to_camera(point[None], E), K)[0]).astype(int)
        ray = E[:3, :3].T @ np.array([(x - K.cx) / K.fx, (y - K.cy) / K.fy, 1.0])
        c = camera_center(E)
        mattress_z = -c[1] / ray[1]  # the ray's camera z (ray_cam has z = 1) where it meets y = 0
        assert depth[y, x] < mattress_z - 0.03, (pkl.name, depth[y, x], mattress_z)


def _first_hit(origin: np.ndarray, direction: np.ndarray, tris: np.ndarray) -> float:
    """Möller-Trumbore against every triangle (T, 3, 3): the nearest positive ray parameter."""
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    p = np.cross(direction, e2)
    det = (e1 * p).sum(1)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - tris[:, 0]
    u = (s * p).sum(1) * inv
    q = np.cross(s, e1)
    v = (q * direction).sum(1) * inv
    t = (q * e2).sum(1) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-6)
    return float(t[hit].min()) if hit.any() else np.inf


@pytest.mark.slow
def test_depth_at_a_joint_s_pixel_is_what_a_ray_cast_against_the_meshes_finds(tiny_synth, anny_body):
    from PIL import Image

    from blanketgen.camera import camera_center
    from blanketgen.config import load_config
    from blanketgen.datasets.safe_pickle import safe_load
    from blanketgen.mesh.grid import quads_to_triangles
    from blanketgen.runner.context import build_context
    from blanketgen.runner.scene import segment_scene
    from blanketgen.scene.props import pillow_from_spec

    cfg = load_config(tiny_synth / "cfg.yaml")
    seg = next(
        s
        for s in json.loads((tiny_synth / "augmented" / "segments.json").read_text())["segments"]
        if "_full_" in s["video"] and s["frames"]
    )
    src = tiny_synth / "source"
    ctx = build_context(cfg, anny_body, src / "sequenceFiles" / "test" / f"{seg['sequence']}.pkl", "test", src)
    sc = segment_scene(ctx, cfg, 0, seg["start"], ctx.n)
    blanket = np.load(tiny_synth / "augmented" / "work" / seg["task_id"] / "blanket.npy")
    # The twin's mattress, as the sequence file describes it, in the world: not the runner's plan.
    scene = safe_load(src / "sequenceFiles" / "test" / f"{seg['sequence']}.pkl")["blanketgen_scene"]
    bed = scene["bed"]
    u, n = np.array(bed["head_axis"]), np.array(bed["down"])
    w = np.cross(n, u)
    L, W = bed["size"]
    top = [np.array(bed["centre"]) + a * L / 2 * u + b * W / 2 * w for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    mattress = np.array([[top[0], top[1], top[2]], [top[0], top[2], top[3]]])
    # The body the runner posed lies on that mattress: within its length and width, its lowest
    # point on the top (n points down, into the mattress), neither sunk into it nor floating.
    on_bed = ctx.bodies[0].vertices[seg["start"]] - np.array(bed["centre"])
    assert np.abs(on_bed @ u).max() < L / 2 and np.abs(on_bed @ w).max() < W / 2
    assert -0.03 < (on_bed @ n).max() < 0.01
    cushion = pillow_from_spec(scene["pillow"], u, -n)
    mattress = np.concatenate([mattress, cushion.vertices[cushion.triangles]])  # what the head lies on
    pelvis0 = ctx.bodies[0].joints[seg["start"], 0]  # the runner pins a synthetic segment at its first frame's pelvis
    body = ctx.bodies[0]
    E = kinect.mount(np.zeros(3)).depth  # the world's depth camera, not the runner's pinned one
    K = kinect.depth_intrinsics()
    centre = camera_center(E)
    for i in (0, seg["frames"] - 1):  # the first frame after settling and the last one written
        f = seg["start"] + i
        tris = np.concatenate(
            [body.vertices[f][body.faces], (blanket[i] + pelvis0)[quads_to_triangles(sc.plan.blanket_quads)], mattress]
        ).astype(np.float64)
        depth = (
            np.asarray(
                Image.open(
                    tiny_synth / "augmented" / "depth" / "test" / seg["sequence"] / seg["video"] / f"depth_{f:05d}.png"
                )
            ).astype(float)
            / 1000.0
        )
        for j in (15, 4, 0):  # head (visible), a knee and the pelvis (under the blanket)
            x, y = np.round(project(world_to_camera(body.joints[f, j][None], E), K)[0]).astype(int)
            ray_cam = np.array([(x - K.cx) / K.fx, (y - K.cy) / K.fy, 1.0])
            t = _first_hit(centre, E[:3, :3].T @ ray_cam, tris)  # ray_cam has z = 1: t is the camera z directly
            assert depth[y, x] == pytest.approx(t, abs=0.0015), (i, j)
            if j != 15:
                assert t < world_to_camera(body.joints[f, j][None], E)[0, 2] - 0.02  # the blanket lies above the joint


@pytest.mark.slow
def test_every_image_records_its_recording_s_protocol_in_both_jsons(tiny_synth):
    meta = json.loads((tiny_synth / "recordings.json").read_text())
    for name in ("3DPW_test.json", "coco_keypoints_test.json"):
        images = json.loads((tiny_synth / "augmented" / "json" / name).read_text())["images"]
        for im in images:
            want = meta[im["source_sequence"]]
            assert {k: im["protocol"][k] for k in ("movement", "bip", "blanket", "bpm", "hand", "lighting")} == {
                k: want[k] for k in ("movement", "bip", "blanket", "bpm", "hand", "lighting")
            }
            assert im["protocol"]["participant"]["code"] == want["participant"]["code"]


def test_a_half_pulled_blanket_starts_folded_over_the_shins_keeping_its_edge_lengths():
    from blanketgen.config import SceneConfig
    from blanketgen.scene.placement import FOLD_LAYER_M, blanket_grid
    from blanketgen.synth.subjects import sample_participants

    skel = sample_participants(1)[0].skeleton()
    joints = (skel - skel[0]) @ np.array(
        [[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]
    ).T  # lying face up: head toward -Z, front up
    axes = np.array([[0.0, 0, -1], [-1.0, 0, 0], [0, -1.0, 0]])  # u toward the head, w, n down
    body = joints + [0.0, 0.1, 0.0]
    cfg = SceneConfig()
    flat, quads = blanket_grid(body, joints, axes, cfg, 24, "full")
    half, quads_h = blanket_grid(body, joints, axes, cfg, 24, "half")
    assert np.array_equal(quads, quads_h)
    edges = np.concatenate([quads[:, [0, 1]], quads[:, [1, 2]]])
    same_layer = np.isclose((half[edges[:, 0]] - half[edges[:, 1]]) @ axes[2], 0.0)
    lengths = lambda v: np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
    assert same_layer.mean() > 0.8
    assert np.allclose(lengths(half)[same_layer], lengths(flat)[same_layer])  # folding keeps every in-layer edge
    u = half @ axes[0]
    shins = 0.375 * (joints[4] + joints[5]) + 0.125 * (joints[7] + joints[8])
    toes = 0.5 * (joints[10] + joints[11])
    assert (
        u.max() == pytest.approx(shins @ axes[0]) and u.min() > toes @ axes[0] - 0.13
    )  # from the shins to past the toes
    heights = np.unique(np.round(-(half @ axes[2]) / FOLD_LAYER_M, 6))
    assert len(heights) >= 3  # several layers, each above the one below


def test_a_half_blanket_wider_than_the_bed_lies_within_its_sides_folded_in_keeping_its_edges():
    from blanketgen.config import SceneConfig
    from blanketgen.scene.placement import plan_on_bed
    from blanketgen.synth.source import BED_SIZE_M, bed_plan
    from blanketgen.synth.subjects import sample_participants

    skel = sample_participants(1)[0].skeleton()
    joints = (skel - skel[0]) @ np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]).T + [0.0, 0.1, 0.0]
    bed = bed_plan()
    cfg = SceneConfig()
    assert cfg.blanket_size_m[1] > BED_SIZE_M[1]  # the blanket is wider than the mattress
    half = plan_on_bed(joints[None], joints[None], bed.bed, bed.bed_size, bed.bed_thickness, cfg, 30, "half")
    full = plan_on_bed(joints[None], joints[None], bed.bed, bed.bed_size, bed.bed_thickness, cfg, 30, "full")
    across = half.blanket_vertices[:, 0]  # world x: across the mattress (centred on x = 0)
    assert np.abs(across).max() <= BED_SIZE_M[1] / 2 + 1e-9
    assert np.abs(full.blanket_vertices[:, 0]).max() == pytest.approx(cfg.blanket_size_m[1] / 2)  # full: flat
    q = half.blanket_quads
    edges = np.concatenate([q[:, [0, 1]], q[:, [1, 2]]])
    height = half.blanket_vertices[:, 1]
    same_layer = np.isclose(height[edges[:, 0]], height[edges[:, 1]])
    length = lambda v: np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
    assert same_layer.mean() > 0.8
    assert np.allclose(length(half.blanket_vertices)[same_layer], length(full.blanket_vertices)[same_layer])
    assert len(np.unique(np.round(half.blanket_vertices, 6), axis=0)) == len(height)  # no two layers touch


@pytest.mark.parametrize("movement", range(1, 9))
def test_a_full_blanket_starts_below_the_neck_in_every_movement(movement):
    # BlanketSet's full blanket covers "the entire body excluding the face" (chapter 8).
    from blanketgen.body.skeleton import forward_kinematics
    from blanketgen.config import SceneConfig
    from blanketgen.scene.placement import plan_on_bed
    from blanketgen.synth.motion import recording_motion
    from blanketgen.synth.source import bed_plan

    poses = recording_motion(movement, 120, timings=1).poses[:1]
    skel = sample_participants(1)[0].skeleton()
    joints = forward_kinematics(poses, np.zeros((1, 3)), skel)
    bed = bed_plan()
    plan = plan_on_bed(joints, joints, bed.bed, bed.bed_size, bed.bed_thickness, SceneConfig(), 30, "full")
    toward_head = bed.bed.axes[0]
    top = (plan.blanket_vertices @ toward_head).max()
    assert top < joints[0, 12] @ toward_head  # the neck, and so the face, left out
    assert top > joints[0, 0] @ toward_head  # the body under it
