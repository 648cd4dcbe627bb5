"""The HTML report at the dissertation's scale: 96,399 frames (BlanketGen-3DPW's kept frames).

    .venv/bin/python benchmarks/html_report.py [--frames 96399] [--people 1.3]

Writes a synthetic output folder's jsons (no images: the page links them, the browser shows
a broken image), builds ``report/index.html`` from it and opens it in chromium through
playwright: the page's size, the seconds to build it, to show the first frame's data, to
apply a coverage filter and a sequence filter, and to step 200 frames with the arrow key.
The same page with 1,000 frames is timed first, in the same process, as the baseline.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from blanketgen.annotate import coco, report, segments
from blanketgen.annotate.formats import FORMATS
from blanketgen.browse.page import write_html_report
from blanketgen.simulate.segments import EndReason


def fake_output(out: Path, frames: int, people_per_frame: float, rng: np.random.Generator) -> None:
    """A split of ``frames`` images over 60 sequences, the COCO json with people as a run writes them."""
    doc = coco.CocoKeypointsJson()
    n_seq = 60
    stats, segs = [], []
    per_seq = frames // n_seq + 1
    for image_id in range(frames):
        q, f = divmod(image_id, per_seq)
        seq, video = f"seq_{q:02d}", f"seq_{q:02d}_p0_f00000"
        doc.add_image(
            image_id,
            f"test/{seq}/{video}/image_{f:05d}.jpg",
            1080,
            1920,
            source_sequence=seq,
            source_frame=f,
            video=video,
        )
        for p in range(1 + int(rng.uniform() < people_per_frame - 1)):
            kp = np.concatenate([rng.uniform(0, 1000, (17, 2)).round(2), rng.integers(0, 3, (17, 1))], axis=1)
            doc.add_annotation(
                image_id,
                {
                    "category_id": 1,
                    "keypoints": kp.reshape(-1).tolist(),
                    "bbox": [10.0, 20.0, 500.0, 900.0],
                    "person_id": p,
                    "blanket_coverage": round(float(rng.uniform()), 4),
                    "hidden_by_blanket": ["left_knee"],
                    "hidden_by_body": [],
                },
            )
    coco.write(FORMATS["coco_keypoints"].file(out, "test"), doc)
    for q in range(n_seq):
        n = min(per_seq, max(frames - q * per_seq, 0))
        stats.append(report.SubjectStats("test", f"seq_{q:02d}", 0, n + 10, 10, 0))
        outcome = segments.SegmentOutcome(
            n, EndReason.END_OF_VALID_FRAMES, 0, 0.0, {}, 0, (0,), {"0": EndReason.END_OF_VALID_FRAMES}, 0
        )
        segs.append(
            segments.SegmentSummary(
                "test",
                f"seq_{q:02d}",
                0,
                f"seq_{q:02d}_p0_f00000",
                0,
                n,
                0,
                "t",
                outcome,
                coverage={"mean": 0.5, "min": 0.1, "max": 0.9} if n else None,
            )
        )
    segments.write(out / "segments.json", segments.SegmentsFile(segs, None, {}, "0" * 64, 2))
    report.write(out / "report.json", report.build_report(stats, segs))


def time_page(frames: int, people: float) -> dict:
    from playwright.sync_api import sync_playwright

    tmp = Path(tempfile.mkdtemp())
    try:
        fake_output(tmp, frames, people, np.random.default_rng(0))
        t = time.perf_counter()
        page_path = write_html_report(tmp)
        build = time.perf_counter() - t
        size_mb = page_path.stat().st_size / 1e6
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=shutil.which("chromium") or "chromium", args=["--no-sandbox"])
            page = browser.new_page()
            t = time.perf_counter()
            page.goto(page_path.as_uri())
            page.wait_for_function("document.getElementById('match-count').textContent.length > 0")
            load = time.perf_counter() - t
            t = time.perf_counter()
            page.fill("#cov-min", "0.5")
            page.wait_for_function(
                "!document.getElementById('match-count').textContent.startsWith(" + f"'{frames} of')"
            )
            cov = time.perf_counter() - t
            t = time.perf_counter()
            page.select_option("#seq-filter", "test/seq_07")
            seq = time.perf_counter() - t
            t = time.perf_counter()
            for _ in range(200):
                page.keyboard.press("ArrowRight")
            step = (time.perf_counter() - t) / 200
            browser.close()
        return {
            "frames": frames,
            "page_mb": size_mb,
            "build_s": build,
            "load_s": load,
            "coverage_filter_s": cov,
            "sequence_filter_s": seq,
            "arrow_step_s": step,
        }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=96399)
    ap.add_argument("--people", type=float, default=1.3, help="mean annotated people per frame")
    args = ap.parse_args()
    base = time_page(1000, args.people)
    big = time_page(args.frames, args.people)
    print(f"{'':>20} {'1,000 frames':>14} {f'{args.frames:,} frames':>16} {'ratio':>8}")
    for k in ("page_mb", "build_s", "load_s", "coverage_filter_s", "sequence_filter_s", "arrow_step_s"):
        print(f"{k:>20} {base[k]:>14.3f} {big[k]:>16.3f} {big[k] / max(base[k], 1e-9):>8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
