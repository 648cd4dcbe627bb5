"""A real SMPL-format model file small enough to write in a test: an octahedron per joint."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from blanketgen.body.joints import SMPL_PARENTS
from blanketgen.testing.py2pickle import Ch, CscMatrix, dumps_py2
from blanketgen.testing.scenes import TPOSE


def write_toy_smpl(folder: Path, name: str = "SMPL_NEUTRAL.pkl", official: bool = False) -> Path:
    """A real SMPL-format model file: an octahedron per joint.

    Each joint's 6 vertices are skinned to it alone and the joint regressor averages them,
    so posed joints follow SMPL's kinematics exactly; shape blend shapes scale the body.
    ``official``: in the layout of the downloaded files (a Python 2 pickle, arrays as
    chumpy objects, the regressors scipy sparse, the extra keys those files carry);
    otherwise plain numpy arrays in a Python 3 pickle.
    """
    folder.mkdir(parents=True, exist_ok=True)
    offs = 0.03 * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    tri = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    v = (TPOSE[:, None] + offs[None]).reshape(-1, 3)
    # smplx reads face keypoints at SMPL's vertex ids, so the file has SMPL's 6890 vertices;
    # those past the octahedra sit at the pelvis, skinned to it, in no face.
    v = np.concatenate([v, np.repeat(TPOSE[:1], 6890 - len(v), axis=0)])
    V = len(v)
    faces = np.concatenate([tri + 6 * j for j in range(24)])
    weights = np.zeros((V, 24))
    weights[np.arange(144), np.arange(144) // 6] = 1.0
    weights[144:, 0] = 1.0
    J_reg = weights.T.copy()
    J_reg[:, 144:] = 0.0
    J_reg /= 6.0
    shapedirs = np.zeros((V, 3, 10))
    shapedirs[:, :, 0] = 0.05 * (v - v.mean(0))  # beta 0 makes the body bigger
    kintree = np.array([[4294967295] + list(SMPL_PARENTS[1:]), list(range(24))], dtype=np.int64)
    model = {
        "v_template": v,
        "shapedirs": shapedirs,
        "posedirs": np.zeros((V, 3, 207)),
        "J_regressor": J_reg,
        "weights": weights,
        "kintree_table": kintree,
        "f": faces.astype(np.int64),
    }
    path = folder / name
    if official:
        model = {
            "J_regressor_prior": CscMatrix(J_reg),
            "f": model["f"].astype(np.uint32),
            "J_regressor": CscMatrix(J_reg),
            "kintree_table": kintree,
            "J": Ch(TPOSE.copy()),
            "weights_prior": Ch(weights),
            "weights": Ch(weights),
            "vert_sym_idxs": np.arange(V),
            "posedirs": Ch(model["posedirs"]),
            "pose_training_info": {"numhidden": 0},
            "bs_style": "lbs",
            "v_template": Ch(v),
            "shapedirs": Ch(shapedirs),
            "bs_type": "lrotmin",
        }
        path.write_bytes(dumps_py2(model))
        return path
    with open(path, "wb") as fh:
        pickle.dump(model, fh)
    return path
