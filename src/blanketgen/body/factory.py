"""The body model a config names (``body_model``), built on demand so that only the process
that poses bodies imports torch and anny (or smplx)."""

from __future__ import annotations

from pathlib import Path

from blanketgen.body.base import BodyModel
from blanketgen.extras import require


def make_body_model(name: str, smpl_dir: Path | None = None) -> BodyModel:
    """``smpl_dir``: SmplBody checks that the folder and its files exist."""
    if name == "smpl":
        if smpl_dir is None:
            raise ValueError("--body-model smpl needs --smpl-dir: the folder with your SMPL model files")
        require("smpl", "--body-model smpl")
        from blanketgen.body.smpl_model import SmplBody

        return SmplBody(smpl_dir)
    if name == "smplx":
        if smpl_dir is None:
            raise ValueError("--body-model smplx needs --smpl-dir: the folder with your SMPL-X model files")
        require("smpl", "--body-model smplx")
        from blanketgen.body.smplx_model import SmplxBody

        return SmplxBody(smpl_dir)
    require("body", "the anny body model")
    from blanketgen.body.anny_model import AnnyBody

    if smpl_dir is not None:  # anny shaped like each subject's SMPL mesh (body.anny_model)
        require("smpl", "--smpl-dir with the anny body")
        return AnnyBody(smpl_dir=smpl_dir)
    return AnnyBody()
