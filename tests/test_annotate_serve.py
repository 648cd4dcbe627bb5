"""`blanketgen annotate serve`: a drag on the correction page is a keyframe that flow carries to
the neighbouring frames (checked against the generated recording's known motion), the toggle
and undo do what the page says, the server answers 127.0.0.1 only, a killed server loses no
saved edit, and bad input is one line naming the file or the port."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from blanketgen.cli import main
from blanketgen.labelling.correct import Correction, CorrectionError
from blanketgen.labelling.export import export_coco
from blanketgen.labelling.recording import Recording
from blanketgen.labelling.serve import CorrectionServer
from blanketgen.labelling.store import JOINTS, AnnotationStore, Points
from blanketgen.testing.bed import COVERED, write_bed_recording

from conftest import chromium

FRAMES, SIZE = 12, (240, 320)
WRIST = 9  # left wrist: the prior has it wrong in every frame
OFF = np.array([18.0, -12.0])  # px, the prior's error at the wrist
LOW_FRAME = 8  # the one frame with an unsure nose


@pytest.fixture(scope="module")
def bed(tmp_path_factory) -> tuple[Path, np.ndarray]:
    folder = tmp_path_factory.mktemp("bed") / "frames"
    return folder, write_bed_recording(folder, FRAMES, SIZE)


def make_annotation(path: Path, folder: Path, truth: np.ndarray) -> Path:
    """A prior as `annotate prior` would write one: the model sure of the visible joints and
    right, the wrist unsure and off by OFF, the covered joints from the twin and hidden."""
    t = len(truth)
    xy = truth.copy()
    xy[:, WRIST] += OFF
    conf = np.full((t, JOINTS), 0.9)
    conf[:, WRIST] = 0.6
    conf[LOW_FRAME, 0] = 0.2
    source = np.full((t, JOINTS), "model", object)
    source[:, list(COVERED)] = "twin"
    conf[:, list(COVERED)] = 0.7
    hidden = np.zeros((t, JOINTS), bool)
    hidden[:, list(COVERED)] = True
    meta = {"recording": str(folder), "frames": t, "width": SIZE[0], "height": SIZE[1], "fps": 30.0}
    with AnnotationStore.create(path, meta) as s:
        s.write_points(Points(xy, conf, source, hidden))
    return path


@pytest.fixture
def correction(bed, tmp_path):
    folder, truth = bed
    store = AnnotationStore.open(make_annotation(tmp_path / "a.sqlite", folder, truth))
    rec = Recording.open(folder)
    yield Correction(store, rec)
    rec.close()
    store.close()


def test_a_drag_is_a_keyframe_and_flow_carries_it_to_every_frame(bed, correction):
    _, truth = bed
    doc = correction.move(5, WRIST, *truth[5, WRIST])
    assert doc["source"][WRIST] == "manual" and doc["xy"][WRIST] == pytest.approx(truth[5, WRIST], abs=0.01)
    assert doc["carried"] == FRAMES - 1 and doc["progress"]["corrections"] == 1
    p = correction.store.points()
    err = np.linalg.norm(p.xy[:, WRIST] - truth[:, WRIST], axis=1)
    assert err.max() < 1.0, err  # the prior was 21.6 px off in every frame
    assert (p.source[:, WRIST] == np.array(["flow"] * 5 + ["manual"] + ["flow"] * 6)).all()
    assert np.allclose(p.xy[:, :WRIST], truth[:, :WRIST])  # the other joints stay


def test_undo_takes_back_the_drag_and_what_flow_carried(bed, correction):
    _, truth = bed
    correction.move(5, WRIST, *truth[5, WRIST])
    correction.move(9, WRIST, *(truth[9, WRIST] + 2))  # a second keyframe bounds the first's reach
    assert correction.store.keyframes(WRIST) == [5, 9]
    back = correction.undo()
    assert back["frame"] == 9 and back["points"]["source"][WRIST] == "flow"
    p = correction.store.points()
    assert np.linalg.norm(p.xy[:, WRIST] - truth[:, WRIST], axis=1).max() < 1.0
    correction.undo()
    p = correction.store.points()
    assert np.allclose(p.xy[:, WRIST], truth[:, WRIST] + OFF) and (p.source[:, WRIST] == "model").all()
    nothing = correction.undo()
    assert nothing["frame"] is None and not nothing["undone"] and nothing["progress"]["corrections"] == 0


def test_the_blanket_toggle_holds_from_this_frame_until_the_state_changed(correction):
    knee = 13
    correction.set_hidden(7, knee, False)  # the blanket slid off the knee at frame 7
    assert list(correction.store.points().hidden[:, knee]) == [True] * 7 + [False] * 5
    correction.set_hidden(10, knee, True)  # and back over it at 10
    correction.set_hidden(4, WRIST, True)
    hidden = correction.store.points().hidden
    assert list(hidden[:, knee]) == [True] * 7 + [False] * 3 + [True] * 2
    assert list(hidden[:, WRIST]) == [False] * 4 + [True] * 8
    assert correction.store.points().source[4, WRIST] == "model"  # a toggle moves nothing
    assert correction.store.progress()["corrections"] == 3
    correction.undo()
    assert not correction.store.points().hidden[:, WRIST].any()


def test_next_low_confidence_frame_wraps_around_and_reviewing_counts(bed, correction):
    assert correction.threshold == 0.5  # the page's default
    assert correction.next_low(2) == LOW_FRAME and correction.next_low(LOW_FRAME) == LOW_FRAME
    assert correction.next_low(10, step=-1) == LOW_FRAME
    correction.threshold = 0.65  # now the unsure wrist is below it in every frame
    assert correction.next_low(2) == 3 and correction.next_low(FRAMES - 1) == 0
    assert correction.next_low(0, step=-1) == FRAMES - 1
    correction.threshold = 0.1
    assert correction.next_low(3) is None
    for f in (0, 1, 1, 4):
        correction.show(f)
    assert correction.store.progress()["reviewed"] == 3


def test_requests_the_annotation_cannot_take_are_refused_and_change_nothing(correction):
    before = correction.store.points()
    with pytest.raises(CorrectionError, match="no frame 12"):
        correction.move(FRAMES, 0, 10, 10)
    with pytest.raises(CorrectionError, match="no joint 17"):
        correction.move(0, JOINTS, 10, 10)
    with pytest.raises(CorrectionError, match="off the 240x320 image"):
        correction.move(0, 0, 10, 400)
    with pytest.raises(CorrectionError, match="threshold"):
        Correction(correction.store, correction.recording, threshold=2.0)
    assert np.array_equal(correction.store.points().xy, before.xy) and correction.store.progress()["corrections"] == 0


@pytest.fixture
def server(correction):
    srv = CorrectionServer(correction, 0)
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    yield srv
    srv.shutdown()
    srv.server_close()


def _request(url: str, body: dict | None = None, headers: dict | None = None) -> tuple[int, bytes]:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data, {"Content-Type": "application/json", **(headers or {})})
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def test_the_server_answers_on_127_0_0_1_and_only_to_its_own_name(server):
    assert server.server_address[0] == "127.0.0.1" and server.url.startswith("http://127.0.0.1:")
    status, page = _request(server.url)
    assert status == 200 and b'src="page.js"' in page
    status, image = _request(server.url + "image/3.jpg")
    assert status == 200 and image[:3] == b"\xff\xd8\xff"  # a JPEG
    assert json.loads(_request(server.url + "api/info")[1])["frames"] == FRAMES
    status, _ = _request(server.url + "api/info", headers={"Host": "attacker.example:80"})
    assert status == 403  # a name that merely resolves to 127.0.0.1 (DNS rebinding) is refused
    req = urllib.request.Request(server.url + "api/undo", b"{}", {"Content-Type": "text/plain"})
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(req, timeout=30)  # what a form on another site could send
    assert e.value.code == 415
    status, body = _request(server.url + "api/move", {"frame": 99, "joint": 0, "x": 1, "y": 1})
    assert status == 400 and "no frame 99" in json.loads(body)["error"]


def test_bad_input_is_one_line_naming_the_file_or_the_port(bed, tmp_path, capsys):
    folder, truth = bed
    assert main(["annotate", "serve", str(tmp_path / "missing.sqlite")]) == 2
    err = capsys.readouterr().err.strip()
    assert "missing.sqlite" in err and len(err.splitlines()) == 1
    ann = make_annotation(tmp_path / "a.sqlite", folder, truth)
    other = tmp_path / "small"
    write_bed_recording(other, 2, (120, 160))
    assert main(["annotate", "serve", str(ann), "--recording", str(other)]) == 2
    err = capsys.readouterr().err.strip()
    assert "small" in err and "120x160" in err and len(err.splitlines()) == 1
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["annotate", "serve", str(ann), "--port", str(port)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"port {port}" in err and "in use" in err and len(err.splitlines()) == 1


def _start(ann: Path, sigint=signal.SIG_DFL) -> tuple[subprocess.Popen, str]:
    """`blanketgen annotate serve ANN --port 0` in a process of its own, SIGINT as ``sigint``
    at its start -> it, and the URL it says."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent / "src")}
    proc = subprocess.Popen(
        [sys.executable, "-m", "blanketgen.cli", "annotate", "serve", str(ann), "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        preexec_fn=lambda: signal.signal(signal.SIGINT, sigint),  # noqa: PLW1509 - one call, no lock taken
    )
    line = proc.stdout.readline()
    url = re.search(r"http://127\.0\.0\.1:\d+/", line)
    if not url:
        proc.kill()
        pytest.fail(f"annotate serve did not say its URL: {line!r} {proc.communicate()[1]}")
    return proc, url.group(0)


@pytest.mark.parametrize("sigint", [signal.SIG_DFL, signal.SIG_IGN], ids=["terminal", "started-in-background"])
def test_ctrl_c_stops_the_server_and_says_what_is_saved(bed, tmp_path, sigint):
    """Ctrl-C in a terminal, or SIGINT to a server a script started with `&` (which inherits
    SIGINT ignored)."""
    folder, truth = bed
    proc, url = _start(make_annotation(tmp_path / "a.sqlite", folder, truth), sigint)
    assert _request(url + "api/show", {"frame": 3})[0] == 200
    assert _request(url + "api/move", {"frame": 3, "joint": 0, "x": 50.0, "y": 60.0})[0] == 200
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert out.splitlines()[-1] == "stopped: 1 of 12 frames reviewed, 1 correction"


def test_killing_the_server_mid_edit_loses_no_saved_edit(bed, tmp_path):
    folder, truth = bed
    ann = make_annotation(tmp_path / "a.sqlite", folder, truth)
    proc, base = _start(ann)
    try:
        saved: list[tuple[int, int, float, float]] = []
        stop = threading.Event()

        def drag_on() -> None:  # a person dragging joint after joint, frame after frame
            k = 0
            while not stop.is_set():
                f, j = k % FRAMES, k // FRAMES % 11  # distinct (frame, joint): no edit overwrites a keyframe
                x, y = truth[f, j] + (1.5, -1.0)
                try:
                    status, _ = _request(base + "api/move", {"frame": f, "joint": j, "x": x, "y": y})
                except OSError:
                    return  # the server is gone
                if status == 200:
                    saved.append((f, j, x, y))
                k += 1

        thread = threading.Thread(target=drag_on, daemon=True)
        thread.start()
        deadline = time.monotonic() + 60
        while len(saved) < 6 and time.monotonic() < deadline:
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)  # while the next drag is being written
        proc.wait(10)
        stop.set()
        thread.join(30)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
        proc.stderr.close()
    assert len(saved) >= 6
    with sqlite3.connect(ann) as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    with AnnotationStore.open(ann) as s:
        for f, j, x, y in saved:
            k = s.keypoint(f, j)
            assert (k.source, k.x, k.y) == ("manual", x, y), (f, j)
        assert s.progress()["corrections"] >= len(saved)


SCREENSHOT = Path(__file__).resolve().parent.parent / "outputs" / "test-artifacts" / "annotate_serve.png"


@pytest.mark.browser
def test_a_drag_in_the_browser_is_there_after_a_reload_and_carried_to_the_neighbours(bed, server, tmp_path):
    from playwright.sync_api import sync_playwright

    _, truth = bed
    store = server.correction.store
    errors: list[str] = []

    def wait_shown(page, frame: int) -> None:
        page.wait_for_function(
            "f => { const i = document.getElementById('frame'); return i.complete && i.naturalWidth > 0 &&"
            " document.getElementById('current').textContent === `frame ${f} of 11` &&"
            " document.querySelectorAll('circle.joint').length === 17; }",
            arg=frame,
            timeout=15000,
        )

    def at(page, frame: int, joint: int) -> np.ndarray:
        """Where the page draws a joint, in image px, read off the screen: the circle's centre
        against the image's box."""
        img = page.locator("#frame").bounding_box()
        dot = page.locator(f'circle.joint[data-j="{joint}"]').bounding_box()
        cx, cy = dot["x"] + dot["width"] / 2, dot["y"] + dot["height"] / 2
        return np.array([(cx - img["x"]) * SIZE[0] / img["width"], (cy - img["y"]) * SIZE[1] / img["height"]])

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium(), args=["--no-sandbox"])
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 900})
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(server.url + "#5")
            wait_shown(page, 5)
            assert np.linalg.norm(at(page, 5, WRIST) - (truth[5, WRIST] + OFF)) < 1.0  # the prior, as stored
            # 1. Drag the wrist from the prior's place onto the true one, and reload.
            img = page.locator("#frame").bounding_box()
            start = at(page, 5, WRIST)
            scale = img["width"] / SIZE[0]
            page.mouse.move(img["x"] + start[0] * scale, img["y"] + start[1] * scale)
            page.mouse.down()
            target = truth[5, WRIST]
            page.mouse.move(img["x"] + target[0] * scale, img["y"] + target[1] * scale, steps=8)
            page.mouse.up()
            page.wait_for_function("document.getElementById('status').textContent.startsWith('saved')")
            assert "flow carried it to 11 frames" in page.inner_text("#status")
            page.reload()
            wait_shown(page, 5)
            # 2. The keypoint is where it was dropped, a keyframe.
            k = store.keypoint(5, WRIST)
            assert k.source == "manual" and np.hypot(k.x - target[0], k.y - target[1]) < 1.0 / scale
            assert np.linalg.norm(at(page, 5, WRIST) - (k.x, k.y)) < 0.5
            assert "manual" in page.locator(f'#joints-table tr[data-j="{WRIST}"]').inner_text()
            # 3. The export holds it, and the neighbouring frames moved with it (by the recording's
            # known motion), shown so when stepping to them.
            export_coco(store.path, tmp_path / "labels.json")
            coco = json.loads((tmp_path / "labels.json").read_text())["annotations"]
            kp = np.array([a["keypoints"] for a in coco]).reshape(FRAMES, JOINTS, 3)
            assert kp[5, WRIST].tolist() == [round(k.x, 2), round(k.y, 2), 2]
            assert coco[5]["keypoint_source"][WRIST] == "manual"
            expected = truth[:, WRIST] + (k.x, k.y) - truth[5, WRIST]
            assert np.linalg.norm(kp[:, WRIST, :2] - expected, axis=1).max() < 1.0
            assert {a["keypoint_source"][WRIST] for i, a in enumerate(coco) if i != 5} == {"flow"}
            page.keyboard.press("ArrowRight")
            wait_shown(page, 6)
            assert np.linalg.norm(at(page, 6, WRIST) - expected[6]) < 1.0
            # The key n jumps to the next frame with a keypoint below the stated threshold.
            assert "red ring: confidence < 0.5" in page.inner_text("#legend")
            page.keyboard.press("n")
            wait_shown(page, LOW_FRAME)
            # The blanket slid off the left knee here: unticked, it is visible from this frame on.
            knee = page.locator('#joints-table tr[data-j="13"] input.hide')
            assert knee.is_checked()
            knee.uncheck()
            page.wait_for_function("document.getElementById('status').textContent.includes('visible from frame')")
            assert list(store.points().hidden[:, 13]) == [True] * LOW_FRAME + [False] * (FRAMES - LOW_FRAME)
            assert "reviewed 3 of 12 frames · 2 corrections" in page.inner_text("#progress")
            SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(SCREENSHOT))
            # ctrl-z twice: the toggle, then the drag and what flow carried; the page goes to frame 5.
            page.keyboard.press("Control+z")
            page.wait_for_function("document.getElementById('status').textContent.startsWith('undone')")
            assert store.points().hidden[:, 13].all()
            page.keyboard.press("Control+z")
            wait_shown(page, 5)
            assert np.linalg.norm(at(page, 5, WRIST) - (truth[5, WRIST] + OFF)) < 1.0
            assert np.allclose(store.points().xy[:, WRIST], truth[:, WRIST] + OFF)
            assert "0 corrections" in page.inner_text("#progress")
        finally:
            browser.close()
    assert errors == []
