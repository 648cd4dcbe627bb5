import numpy as np
from scipy.spatial import ConvexHull

from blanketgen.annotate.coverage import blanket_coverage
from blanketgen.camera import Intrinsics


def _sphere(n=400, r=0.3, centre=(0.0, 0.0, 2.0)):
    k = np.arange(n) + 0.5
    phi, theta = np.arccos(1 - 2 * k / n), np.pi * (1 + 5**0.5) * k
    v = r * np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], 1)
    f = ConvexHull(v).simplices
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    flip = (np.cross(b - a, c - a) * a).sum(1) < 0
    f[flip] = f[flip][:, ::-1]
    return v + centre, f


def test_coverage_reads_the_blanket_alpha_over_the_visible_half():
    K = Intrinsics(100.0, 100.0, 49.5, 49.5, 100, 100)
    v, f = _sphere()
    alpha = np.zeros((100, 100))
    assert blanket_coverage(alpha, v, f, K) == 0.0
    alpha[:] = 1.0
    assert blanket_coverage(alpha, v, f, K) == 1.0
    alpha[:, 50:] = 0.0  # blanket over the left half of the picture
    assert 0.4 < blanket_coverage(alpha, v, f, K) < 0.6
    # Only the camera-facing half counts: the back of the sphere does not dilute it.
    alpha[:] = 0.0
    alpha[35:65, 35:65] = 1.0  # a patch over the middle of the visible disc
    visible_share = blanket_coverage(alpha, v, f, K)
    assert visible_share > 0.3
    assert np.isnan(blanket_coverage(alpha, v - [0, 0, 5], f, K))  # behind the camera


def test_a_joint_under_the_blanket_is_hidden_and_one_beside_it_is_not():
    from blanketgen.annotate.visibility import first_hit, hidden_by_blanket
    from blanketgen.scene.placement import grid, quads_to_triangles

    K = Intrinsics(100.0, 100.0, 49.5, 49.5, 100, 100)
    local, quads = grid((0.4, 0.4), 4)
    blanket = local + [0.0, 0.0, 1.5]  # a 40 cm square facing the camera, 1.5 m away
    tri = quads_to_triangles(quads)
    joints = np.array([[0.0, 0.0, 2.0],   # behind the blanket
                       [0.6, 0.0, 2.0],   # beside it
                       [0.0, 0.0, 1.2],   # in front of it
                       [0.0, 0.0, 2.0]])  # behind, but something held out covers the blanket there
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
