"""labelling.store: the prior and every edit are on disk when written, undo restores, and progress counts."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal

import numpy as np
import pytest

from blanketgen.labelling.store import JOINTS, AnnotationStore, Keypoint, Points, Source, StoreError

META = {"recording": "rec.mp4", "frames": 4, "width": 64, "height": 48, "fps": 30.0}


def _prior(t: int = 4) -> Points:
    xy = np.arange(t * JOINTS * 2, dtype=float).reshape(t, JOINTS, 2)
    return Points(xy, np.full((t, JOINTS), 0.5), np.full((t, JOINTS), "model", object), np.zeros((t, JOINTS), bool))


def test_prior_round_trips_and_an_existing_file_is_refused(tmp_path):
    path = tmp_path / "a.sqlite"
    with AnnotationStore.create(path, META) as s:
        s.write_points(_prior())
    with AnnotationStore.open(path) as s:
        p = s.points()
        assert s.meta["recording"] == "rec.mp4"
        np.testing.assert_array_equal(p.xy, _prior().xy)
        assert (p.source == "model").all() and not p.hidden.any()
    with pytest.raises(StoreError, match="already exists"):
        AnnotationStore.create(path, META)


def test_edit_then_undo_restores_the_prior(tmp_path):
    with AnnotationStore.create(tmp_path / "a.sqlite", META) as s:
        s.write_points(_prior())
        s.edit([Keypoint(2, 5, 10.0, 11.0, 1.0, Source.MANUAL, True)])
        k = s.keypoint(2, 5)
        assert (k.x, k.y, k.source, k.hidden) == (10.0, 11.0, Source.MANUAL, True)
        assert s.keyframes(5) == [2] and s.progress()["corrections"] == 1
        s.undo()
        assert s.keypoint(2, 5).source == Source.MODEL and s.keyframes(5) == []
        assert s.progress()["corrections"] == 0 and s.undo() == []
        with pytest.raises(StoreError, match="no frame 9"):
            s.edit([Keypoint(9, 0, 0.0, 0.0, 1.0, Source.MANUAL, False)])


def _edit_forever(path: str, ready) -> None:
    s = AnnotationStore.open(path)
    i = 0
    while True:
        s.edit([Keypoint(i % 4, i % JOINTS, float(i), float(i), 1.0, Source.MANUAL, False)])
        s.set_meta(last=i)
        if i == 50:
            ready.set()
        i += 1


def test_a_killed_writer_loses_no_committed_edit(tmp_path):
    path = tmp_path / "a.sqlite"
    with AnnotationStore.create(path, META) as s:
        s.write_points(_prior())
    ready = mp.get_context("fork").Event()
    p = mp.get_context("fork").Process(target=_edit_forever, args=(str(path), ready))
    p.start()
    assert ready.wait(30)
    os.kill(p.pid, signal.SIGKILL)
    p.join()
    with AnnotationStore.open(path) as s:
        last = s.meta["last"]
        assert last >= 50 and s.progress()["corrections"] >= last + 1
        k = s.keypoint(last % 4, last % JOINTS)
        assert k.source == Source.MANUAL
