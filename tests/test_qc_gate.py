"""The quality-control gate on tiny scenes (benchmarks/qc_reasons.py's, over a stand-in
body and a 10 x 10 blanket): a scene in which any correct cloth must fail ends with its
reason on every backend; where no reason fires, checks that QC does not use (winding
numbers, brute-force distances, edge lengths from the rest grid) find the kept blanket
within the limits."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from blanketgen.runner.demo import look_at

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "qc_reasons.py"
_spec = importlib.util.spec_from_file_location("qc_reasons", _PATH)
assert _spec is not None and _spec.loader is not None
qcb = importlib.util.module_from_spec(_spec)
sys.modules["qc_reasons"] = qcb
_spec.loader.exec_module(qcb)

FRAMES = {"sink": 8, "tunnel": 21, "apart": 16, "flick": 4, "slide": 6, "lift": 6}


def lying_body(frames: int, box: bool = False) -> "qcb.Body":
    """A lying body 1.7 m long (world z), 0.44 m wide (x), 0.24 m thick (y, toward the
    camera), held still: an ellipsoid, or a box with vertices at most 6 cm apart; joints
    where plan_scene reads them (pelvis, knees, ankles, toes, head)."""
    if box:
        m = trimesh.creation.box(extents=(0.44, 0.24, 1.7))
        v, f = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, 0.06)
    else:
        m = trimesh.creation.icosphere(subdivisions=3)
        v, f = m.vertices * np.array([0.22, 0.12, 0.85]), m.faces
    joints = np.zeros((24, 3))
    joints[15] = [0.0, 0.0, -0.8]  # head
    joints[[4, 5]] = [[-0.1, 0.0, 0.4], [0.1, 0.0, 0.4]]  # knees
    joints[[7, 8]] = [[-0.1, 0.0, 0.75], [0.1, 0.0, 0.75]]  # ankles
    joints[[10, 11]] = [[-0.1, 0.0, 0.82], [0.1, 0.0, 0.82]]  # toes
    return qcb.Body(np.repeat(v[None], frames, 0).astype(np.float32), np.asarray(f), joints)


def scene(name: str) -> "qcb.Scene":
    """A benchmark scene over the stand-in body, under a 10 x 10 blanket. ``apart`` takes
    boxes under a 15 x 15 one: over two ellipsoids (or boxes under 10 x 10 or 20 x 20) one
    backend's blanket slides off over a body rather than stretch (docs/backends.md)."""
    T = FRAMES[name]
    E = np.tile(look_at(np.array([0.0, 2.0, 0.45]), np.zeros(3), np.array([0.0, 0.0, 1.0])), (T, 1, 1))
    return qcb.build(name, lying_body(T, box=name == "apart"), E, qcb.config(name, 15 if name == "apart" else 10, 12))


def test_the_independent_checks_measure_stretch_and_depth():
    plan = scene("slide").job.plan
    rest, quads = plan.blanket_vertices, plan.blanket_quads
    assert np.allclose(qcb.edge_stretch(rest * 1.3, rest, quads), 1.3)
    v, f = qcb.bed_mesh(plan)
    top = plan.bed.origin
    points = np.stack([top + 0.02 * plan.normal, top - 0.02 * plan.normal])  # 2 cm into the bed, 2 cm above it
    assert np.allclose(qcb.inside_depths(points, [(v, f)]), [0.02, 0.0])


def test_a_body_faster_than_the_collider_shell_is_cut_before_the_cloth():
    o = qcb.run(scene("flick"), "newton")
    assert (o.reason, o.kept) == ("body_too_fast", 2)  # frames 0 and 1 are still


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["newton", pytest.param("blender", marks=pytest.mark.blender)])
@pytest.mark.parametrize("name", ["sink", "tunnel", "apart"])
def test_a_scene_any_cloth_must_fail_fires_its_reason(name, backend):
    o = qcb.run(scene(name), backend)
    assert o.reason == qcb.FORCED[name], o
    assert 0 < o.kept < o.frames, o


@pytest.mark.slow
@pytest.mark.parametrize("name", ["slide", "lift"])
def test_the_blanket_newton_keeps_is_within_the_limits(name):
    o = qcb.run(scene(name), "newton")
    assert o.kept > 1, o
    assert qcb.expected(o) == "yes", o
