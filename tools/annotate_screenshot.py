"""Writes docs/img/annotate_serve.png: the correction page (`blanketgen annotate serve`) on a
generated in-bed recording (blanketgen.testing.bed) with a prior of every source, a few
corrections made and frames reviewed, as a person sees it in chromium.

    PYTHONPATH=src python tools/annotate_screenshot.py [OUT.png]
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np
from playwright.sync_api import sync_playwright

from blanketgen.labelling.correct import Correction
from blanketgen.labelling.recording import Recording
from blanketgen.labelling.serve import CorrectionServer
from blanketgen.labelling.store import JOINTS, AnnotationStore, Points
from blanketgen.testing.bed import COVERED, write_bed_recording

FRAMES, SIZE, SHOWN = 60, (360, 480), 40
OUT = Path(__file__).resolve().parent.parent / "docs" / "img" / "annotate_serve.png"


def prior(truth: np.ndarray) -> Points:
    """What `annotate prior` might give: the model close and sure on the upper body, flow on the
    left wrist, the right wrist unsure and off, the covered joints from the twin, hidden."""
    rng = np.random.default_rng(3)
    t = len(truth)
    xy = truth + rng.normal(0, 1.2, truth.shape)
    conf = rng.uniform(0.8, 0.97, (t, JOINTS))
    source = np.full((t, JOINTS), "model", object)
    source[:, 9], conf[:, 9] = "flow", 0.72
    xy[:, 10] += (9.0, 7.0)
    conf[:, 10] = 0.32
    covered = list(COVERED)
    source[:, covered] = "twin"
    conf[:, covered] = rng.uniform(0.55, 0.7, (t, len(covered)))
    xy[:, covered] += rng.normal(0, 4.0, (t, len(covered), 2))
    hidden = np.zeros((t, JOINTS), bool)
    hidden[:, covered] = True
    return Points(xy, conf, source, hidden)


def main(out: Path = OUT) -> None:
    tmp = Path(tempfile.mkdtemp(prefix="annotate_screenshot_"))
    try:
        folder = tmp / "SY01_mov3_half_frames"
        truth = write_bed_recording(folder, FRAMES, SIZE, drift=(0.3, -0.2))
        meta = {"recording": str(folder), "frames": FRAMES, "width": SIZE[0], "height": SIZE[1], "fps": 30.0}
        with AnnotationStore.create(tmp / "SY01_mov3_half.sqlite", meta) as store, Recording.open(folder) as rec:
            store.write_points(prior(truth))
            c = Correction(store, rec)
            for f in range(SHOWN):
                c.show(f)
            c.move(SHOWN, 8, *truth[SHOWN, 8])  # the right elbow, set by hand on the shown frame
            c.move(12, 14, *truth[12, 14])
            c.set_hidden(30, 9, False)
            server = CorrectionServer(c, 0)
            threading.Thread(target=server.serve_forever, daemon=True).start()
            try:
                with sync_playwright() as p:
                    browser = p.chromium.launch(executable_path=shutil.which("chromium"), args=["--no-sandbox"])
                    page = browser.new_page(viewport={"width": 1000, "height": 790})
                    page.goto(f"{server.url}#{SHOWN}")
                    page.wait_for_function(
                        "document.getElementById('frame').complete &&"
                        " document.querySelectorAll('circle.joint').length === 17"
                    )
                    page.locator('#joints-table tr[data-j="8"]').click()  # select the corrected elbow
                    out.parent.mkdir(parents=True, exist_ok=True)
                    page.screenshot(path=str(out))
                    browser.close()
            finally:
                server.shutdown()
                server.server_close()
    finally:
        shutil.rmtree(tmp)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT)
