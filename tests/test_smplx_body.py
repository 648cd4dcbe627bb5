"""--body-model smplx on a generated SMPL-X file (an octahedron per joint, SMPL-X's 10,475
vertices): the 165 pose values go to the right blocks and the joints come back as SMPL's 24,
checked against SMPL's forward kinematics written in the tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import TPOSE, smpl_fk

# SMPL-X's kinematic tree: SMPL's first 22, the jaw and eyes off the head, 15 finger joints off
# each wrist (index, middle, pinky, ring, thumb; three each).
_FINGERS = [p for base in (20, 21) for p in [base, None, None] * 5]
PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15]
for k, p in enumerate(_FINGERS):
    PARENTS.append(p if p is not None else 25 + k - 1 if k < 15 else 40 + (k - 15) - 1)
V = 10475


def _rest_joints() -> np.ndarray:
    """(55, 3): SMPL's T-pose for the body, the fingers in a row off each wrist."""
    j = np.zeros((55, 3))
    j[:22] = TPOSE[:22]
    j[22:25] = TPOSE[15] + [[0.0, -0.05, 0.05], [0.03, 0.02, 0.07], [-0.03, 0.02, 0.07]]
    for side, base, wrist in ((1.0, 25, 20), (-1.0, 40, 21)):
        for f in range(5):
            for s in range(3):
                j[base + 3 * f + s] = TPOSE[wrist] + [side * 0.03 * (s + 1), 0.0, 0.02 * (f - 2)]
    return j


def write_toy_smplx(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    offs = 0.01 * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    tri = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    J = _rest_joints()
    v = (J[:, None] + offs[None]).reshape(-1, 3)
    v = np.concatenate([v, np.repeat(J[:1], V - len(v), axis=0)])
    weights = np.zeros((V, 55))
    weights[np.arange(330), np.arange(330) // 6] = 1.0
    weights[330:, 0] = 1.0
    reg = weights.T.copy()
    reg[:, 330:] = 0.0
    reg /= 6.0
    path = folder / "SMPLX_NEUTRAL.npz"
    np.savez(
        path,
        v_template=v,
        shapedirs=np.zeros((V, 3, 20)),
        posedirs=np.zeros((V, 3, 54 * 9)),
        J_regressor=reg,
        weights=weights,
        kintree_table=np.array([[4294967295, *PARENTS[1:]], list(range(55))], dtype=np.int64),
        f=np.concatenate([tri + 6 * j for j in range(55)]).astype(np.int64),
        hands_componentsl=np.eye(45),
        hands_componentsr=np.eye(45),
        hands_meanl=np.zeros(45),
        hands_meanr=np.zeros(45),
        lmk_faces_idx=np.zeros(51, dtype=np.int64),
        lmk_bary_coords=np.full((51, 3), 1 / 3),
        dynamic_lmk_faces_idx=np.zeros((79, 17), dtype=np.int64),
        dynamic_lmk_bary_coords=np.full((79, 17, 3), 1 / 3),
    )
    return path


@pytest.mark.slow
def test_smplx_body_poses_the_blocks_and_returns_smpls_joints(tmp_path: Path) -> None:
    pytest.importorskip("smplx")
    from blanketgen.body.factory import make_body_model

    write_toy_smplx(tmp_path / "smplx")
    body = make_body_model("smplx", tmp_path / "smplx")
    rng = np.random.default_rng(2)
    poses = rng.normal(0.0, 0.3, size=(2, 165))
    trans = np.array([[0.1, 0.2, 0.3], [-0.4, 0.0, 1.0]])
    posed = body.pose(poses, np.zeros(10), trans, "n")
    assert posed.joints.shape == (2, 24, 3) and posed.vertices.shape == (2, V, 3)
    smpl = np.concatenate([poses[:, :66], np.zeros((2, 6))], axis=1)
    expected = smpl_fk(smpl, trans, TPOSE)
    assert np.abs(posed.joints[:, :22] - expected[:, :22]).max() < 1e-4
    # SMPL's hand joints are SMPL-X's middle fingers' first joints (the rows' second finger),
    # which follow the wrists.
    wrist_to_hand = np.linalg.norm(posed.joints[:, 22] - posed.joints[:, 20], axis=-1)
    assert np.allclose(wrist_to_hand, np.hypot(0.03, 0.02), atol=1e-4)
    assert np.allclose(body.root_rest(np.zeros(10)), TPOSE[0], atol=1e-6)
    # The finger poses reach the fingers: another left-hand pose moves the left fingers' second
    # joints (their first joints' children), not the right hand's nor the body.
    other = poses.copy()
    other[:, 75:120] += 0.5
    again = body.pose(other, np.zeros(10), trans)
    moved = np.abs(again.vertices[:, :330] - posed.vertices[:, :330]).reshape(2, 55, 6, 3).max(axis=(0, 2, 3))
    assert moved[29] > 1e-3 and moved[44] < 1e-6 and moved[:25].max() < 1e-6


def test_smplx_body_names_the_missing_files(tmp_path: Path) -> None:
    from blanketgen.body.smplx_model import SmplxBody

    tmp_path.joinpath("empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"no SMPL-X model file \(SMPLX_NEUTRAL.npz"):
        SmplxBody(tmp_path / "empty")
