"""Labels a researcher relies on: which keypoints the blanket or a body hides, the masks, COCO."""

import json

import numpy as np
import pytest
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from blanketgen.annotate.coco import CocoKeypointsJson, decode, person_annotation, rle, write
from blanketgen.annotate.labels import HIDDEN, OUTSIDE, VISIBLE, label_frame
from blanketgen.annotate.visibility import hidden_by_blanket
from blanketgen.camera import Intrinsics
from blanketgen.mesh.grid import grid, quads_to_triangles
from blanketgen.mesh.raster import owner_map, rasterize_depth
from blanketgen.mesh.rays import first_hit

K = Intrinsics(100.0, 100.0, 49.5, 49.5, 100, 100)


def box(lo, hi):
    """A closed axis-aligned box mesh (8 vertices, 12 triangles)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    f = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    return v, f


def merge(*meshes):
    vs, fs, n = [], [], 0
    for v, f in meshes:
        vs.append(v)
        fs.append(f + n)
        n += len(v)
    return np.concatenate(vs), np.concatenate(fs)


def test_raster_fills_a_square_with_its_depth_and_the_nearest_owner_wins():
    # A 20 cm square 1 m away covers 20 x 20 pixel centres at f = 100.
    v, f = box([-0.1, -0.1, 1.0], [0.1, 0.1, 1.2])
    d = rasterize_depth(v, f, K)
    assert np.isfinite(d).sum() == 20 * 20  # pixel centres 40..59 lie inside [39.5, 59.5]
    assert np.allclose(d[np.isfinite(d)], 1.0)
    far = box([-0.3, -0.3, 2.0], [0.3, 0.3, 2.2])
    owner, nearest = owner_map([rasterize_depth(*far, K), d])
    assert owner[49, 49] == 1 and owner[49, 36] == 0 and owner[0, 0] == -1
    assert np.isclose(nearest[49, 36], 2.0)
    assert np.isinf(rasterize_depth(v - [0, 0, 3], f, K)).all()  # behind the camera: nothing


def _labels(bodies, joints, landmarks=None, alpha=None, blanket=None):
    alpha = np.zeros((K.height, K.width)) if alpha is None else alpha
    landmarks = landmarks or [np.zeros((0, 3))] * len(bodies)
    tri = None if blanket is None else blanket[1]
    bodies = [tuple(b) + (None,) * (3 - len(b)) for b in bodies]  # (vertices, faces[, face parts])
    return label_frame(K, bodies, joints, landmarks, alpha, None if blanket is None else blanket[0], tri)


def test_a_joint_behind_another_person_or_a_thick_part_of_its_own_body_is_hidden():
    torso = box([-0.15, -0.3, 2.0], [0.15, 0.3, 2.2])
    joint = np.array([[0.0, 0.0, 2.1]])  # inside the torso
    (alone,) = _labels([torso], [joint])
    assert alone.v.tolist() == [VISIBLE]

    other = box([-0.05, -0.05, 1.5], [0.05, 0.05, 1.6])  # someone else's arm in front
    mine, theirs = _labels([torso, other], [joint, np.array([[0.0, 0.0, 1.55]])])
    assert mine.v.tolist() == [HIDDEN] and mine.hidden_by_body[0] and not mine.hidden_by_blanket[0]
    assert theirs.v.tolist() == [VISIBLE]

    hand = box([-0.05, -0.05, 1.85], [0.05, 0.05, 1.9])  # 5 cm thick, its own hand in front
    (self_hidden,) = _labels([merge(torso, hand)], [joint])
    assert self_hidden.v.tolist() == [HIDDEN] and self_hidden.hidden_by_body[0]

    fingertip = box([-0.05, -0.05, 1.89], [0.05, 0.05, 1.9])  # 1 cm: a graze does not hide
    (grazed,) = _labels([merge(torso, fingertip)], [joint])
    assert grazed.v.tolist() == [VISIBLE]


def test_the_parts_around_a_joint_never_hide_it():
    torso = box([-0.15, -0.3, 2.0], [0.15, 0.3, 2.2])
    hand = box([-0.05, -0.05, 1.85], [0.05, 0.05, 1.9])
    v, f = merge(torso, hand)
    parts = np.r_[np.full(12, 1), np.full(12, 20)]  # torso faces: the left thigh's part; the box in front: a wrist's
    joints = np.tile([0.0, 0.0, 2.1], (24, 1))
    (lab,) = _labels([(v, f, parts)], [joints])
    assert lab.v[1] == HIDDEN  # the left hip: a hand in front of it
    assert lab.v[18] == VISIBLE and lab.v[20] == VISIBLE  # elbow and wrist: the hand is their own part


def test_a_landmark_on_the_far_side_of_the_head_is_hidden_one_on_the_near_side_is_not():
    head = box([-0.1, -0.1, 2.0], [0.1, 0.1, 2.2])
    landmarks = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 2.2]])  # front face, back face
    (lab,) = _labels([head], [np.array([[0.0, 0.0, 2.1]])], [landmarks])
    assert lab.v.tolist() == [VISIBLE, VISIBLE, HIDDEN]


def test_blanket_hides_the_joint_under_it_and_the_masks_split_the_silhouette():
    torso = box([-0.15, -0.3, 2.0], [0.15, 0.3, 2.2])
    local, quads = grid((0.4, 0.3), 4)
    blanket = local + [0.0, 0.15, 1.8]  # over the lower half (image rows > 49.5)
    alpha = np.zeros((K.height, K.width))
    alpha[50:, :] = 1.0  # where the render drew blanket
    joints = np.array([[0.0, 0.2, 2.1], [0.0, -0.2, 2.1], [3.0, 0.0, 2.1]])  # under, above, out of the image
    (lab,) = _labels([torso], [joints], alpha=alpha, blanket=(blanket, quads_to_triangles(quads)))
    assert lab.v.tolist() == [HIDDEN, VISIBLE, OUTSIDE]
    assert lab.hidden_by_blanket.tolist() == [True, False, False]
    sil = lab.silhouette_px
    assert lab.visible_mask.sum() + lab.blanket_over_mask.sum() == sil
    assert not (lab.visible_mask & lab.blanket_over_mask).any()
    assert lab.visible_mask[40, 49] and lab.blanket_over_mask[60, 49] and not lab.visible_mask[60, 49]
    assert lab.coverage == pytest.approx(lab.blanket_over_mask.sum() / sil)
    assert 0.4 < lab.coverage < 0.6


def test_a_joint_under_the_blanket_is_hidden_and_one_beside_it_is_not():
    local, quads = grid((0.4, 0.4), 4)
    blanket = local + [0.0, 0.0, 1.5]  # a 40 cm square facing the camera, 1.5 m away
    tri = quads_to_triangles(quads)
    joints = np.array(
        [
            [0.0, 0.0, 2.0],  # behind the blanket
            [0.6, 0.0, 2.0],  # beside it
            [0.0, 0.0, 1.2],  # in front of it
            [0.0, 0.0, 2.0],
        ]
    )  # behind, but something held out covers the blanket there
    alpha = np.zeros((100, 100))
    alpha[35:65, 35:65] = 1.0
    alpha_occluded = alpha.copy()
    hidden, in_image = hidden_by_blanket(joints[:3], blanket, tri, alpha, K)
    assert hidden.tolist() == [True, False, False] and in_image.all()
    alpha_occluded[49:51, 49:51] = 0.0  # a person in front: holdout, alpha 0
    hidden, _ = hidden_by_blanket(joints[3:], blanket, tri, alpha_occluded, K)
    assert not hidden[0]
    assert np.isclose(first_hit(np.array([[0.0, 0.0, 1.0]]), blanket[tri])[0], 1.5)
    _, in_image = hidden_by_blanket(np.array([[5.0, 0.0, 1.0]]), blanket, tri, alpha, K)
    assert not in_image[0]


def _person(rng, cx, cy):
    kp = np.stack([cx + rng.uniform(-20, 20, 17), cy + rng.uniform(-40, 40, 17)], 1)
    v = rng.choice([0, 1, 2], 17, p=[0.1, 0.3, 0.6])
    mask = np.zeros((100, 120), bool)
    mask[int(cy) - 40 : int(cy) + 40, int(cx) - 20 : int(cx) + 20] = True
    blanket = mask & (np.arange(100)[:, None] > cy)
    return kp, v, mask & ~blanket, blanket


def test_coco_keypoints_json_self_evaluates_to_ap_one_and_masks_decode(tmp_path):
    rng = np.random.default_rng(0)
    js = CocoKeypointsJson()
    for image_id in range(3):
        js.add_image(image_id, f"train/seq/v/image_{image_id:05d}.jpg", 120, 100)
        for cx in (30.0, 85.0):
            kp, v, visible, blanket = _person(rng, cx, 50.0)
            js.add_annotation(
                image_id,
                person_annotation(
                    kp,
                    v,
                    [cx - 20, 10, 40, 80],
                    float((visible | blanket).sum()),
                    visible,
                    blanket,
                    v == 1,
                    np.zeros(17, bool),
                    blanket.sum() / (visible | blanket).sum(),
                    person_id=int(cx > 50),
                ),
            )
    path = tmp_path / "coco_keypoints_train.json"
    write(path, js)
    gt = COCO(str(path))
    dets = [
        {"image_id": a["image_id"], "category_id": 1, "keypoints": a["keypoints"], "score": 1.0}
        for a in json.loads(path.read_text())["annotations"]
    ]
    ev = COCOeval(gt, gt.loadRes(dets), "keypoints")
    ev.evaluate(), ev.accumulate(), ev.summarize()
    assert ev.stats[0] == pytest.approx(1.0)
    a = gt.anns[1]
    assert a["num_keypoints"] == sum(1 for x in a["keypoints"][2::3] if x > 0)
    assert all(a["keypoints"][3 * k] == 0 for k in range(17) if a["keypoints"][3 * k + 2] == 0)
    assert (
        gt.annToMask(a).sum() == decode(a["segmentation"]).sum() == 41 * 40
    )  # rows 10-50 visible, 51-89 under the blanket
    assert decode(a["blanket_segmentation"]).sum() == 39 * 40
    m = np.zeros((5, 7), bool)
    m[1:3, 2:6] = True
    assert (decode(rle(m)) == m).all()
