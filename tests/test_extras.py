"""The core works without the optional groups: survey, protocol and evaluate run in a
Python where bpy, torch, anny, smplx and ray cannot be imported, and a command that needs
one says which extra to install, on one line. Also the layout rules of the tree."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

SRC = Path(__file__).resolve().parents[1] / "src" / "blanketgen"

BLOCK = """
import sys
class Block:
    blocked = ("bpy", "torch", "anny", "smplx", "ray", "warp", "newton", "mathutils", "moderngl", "mediapipe", "cv2", "webdataset")
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in self.blocked:
            raise ImportError(f"blocked for the test: {name}")
        return None
sys.meta_path.insert(0, Block())
from blanketgen.cli import main
rc = main(sys.argv[1:])
leaked = sorted(m for m in sys.modules if m.split(".")[0] in Block.blocked)
assert not leaked, leaked
sys.exit(rc)
"""


def _run(args, cwd):
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    return subprocess.run(
        [sys.executable, "-c", BLOCK, *args], check=False, cwd=cwd, capture_output=True, text=True, env=env, timeout=300
    )


def test_study_and_evaluation_tools_run_without_the_optional_groups(tmp_path):
    r = _run(["protocol", "plan", "--participants", "1", "--out", str(tmp_path / "plan.csv")], tmp_path)
    assert r.returncode == 0, r.stderr
    ratings = tmp_path / "ratings.csv"
    ratings.write_text(
        "respondent,recording,model,rating\n"
        + "".join(
            f"r{i},rec{k},{m},{(i + k + (m == 'b')) % 10}\n" for i in range(3) for k in range(2) for m in ("a", "b")
        )
    )
    recs = tmp_path / "recs.csv"
    recs.write_text("recording,participant,bip,sequence,blanket\nrec0,p1,full,knee,black\nrec1,p1,half,knee,white\n")
    r = _run(["survey", str(ratings), "--recordings", str(recs), "--out", str(tmp_path / "survey")], tmp_path)
    assert r.returncode == 0, r.stderr
    gt = {
        "images": [{"id": 0, "file_name": "a.jpg", "sequence": "s", "width": 10, "height": 10}],
        "annotations": [
            {
                "id": 0,
                "image_id": 0,
                "bbox": [0, 0, 1, 1],
                "smpl_joint_cam": np.ones((24, 3)).tolist(),
                "h36m_joints": np.ones((17, 3)).tolist(),
            }
        ],
    }
    (tmp_path / "gt.json").write_text(json.dumps(gt))
    (tmp_path / "p.json").write_text(json.dumps([{"image_id": 0, "joints": np.ones((17, 3)).tolist()}]))
    r = _run(["evaluate", "--gt", str(tmp_path / "gt.json"), "--pred", str(tmp_path / "p.json")], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "mpjpe" in r.stdout


def test_augment_without_the_groups_names_the_extra_on_one_line(tmp_path):
    from conftest import write_fixture

    write_fixture(tmp_path / "pw3d", n_frames=2, size=(32, 48))
    r = _run(["augment", "--pw3d-root", str(tmp_path / "pw3d"), "--out", str(tmp_path / "out"), "--quiet"], tmp_path)
    assert r.returncode == 2
    errors = [line for line in r.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and "'body' extra" in errors[0] and "pip install 'blanketgen[body]'" in errors[0], r.stderr


def test_every_module_is_at_most_300_lines_and_each_engine_is_imported_in_its_own_package():
    for path in SRC.rglob("*.py"):
        text = path.read_text()
        assert text.count("\n") <= 300, f"{path.relative_to(SRC)}: {text.count(chr(10))} lines"
        if path.parent.name != "blender":
            assert "import bpy" not in text and "from bpy" not in text and "mathutils" not in text, path
        if path.parent.name != "raster":
            assert "import moderngl" not in text, path
        if path.relative_to(SRC).as_posix() != "hpe/blazepose.py":
            assert "import mediapipe" not in text, path
        if path.parent.name != "newton":
            assert "import newton" not in text, path


def test_baseline_and_export_name_their_extra_and_the_html_report_needs_none(tmp_path, demo_out):
    aug = demo_out / "augmented"
    r = _run(["baseline", str(aug), "--out", str(tmp_path / "b")], tmp_path)
    assert r.returncode == 2 and "'hpe' extra" in r.stderr and "blanketgen[hpe]" in r.stderr, r.stderr
    r = _run(["export", "webdataset", str(aug), "--out", str(tmp_path / "s")], tmp_path)
    assert r.returncode == 2 and "'webdataset' extra" in r.stderr, r.stderr
    copy = tmp_path / "aug"
    shutil.copytree(aug, copy)
    shutil.rmtree(copy / "report")
    r = _run(["report", str(copy), "--html"], tmp_path)
    assert r.returncode == 0 and (copy / "report" / "index.html").exists(), r.stderr
