"""The HTML report: one self-contained ``OUT/report/index.html``.

Everything the page shows is inlined in it as one json document (no server, no network,
no script from elsewhere); the frames are linked relatively (``../imageFiles/...`` and the
original frames under the input root), so the folder can be copied with its images. The
frame browser pages through the filtered frames in the browser, so a page of a whole
dataset stays quick to open and filter (benchmarks/html_report.py measures it).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from blanketgen.annotate.formats import FORMATS
from blanketgen.annotate.people import FormatError
from blanketgen.annotate.report import DISSERTATION
from blanketgen.body.joints import COCO17, COCO_SKELETON

TEMPLATE = Path(__file__).with_name("template.html")
# Dissertation Table 6.1: HybrIK's PA-MPJPE (mm), pre-trained and fine-tuned on BlanketGen-3DPW.
TABLE_6_1 = {
    "pre-trained": {"3DPW": 44.97, "BlanketGen-3DPW": 52.70},
    "fine-tuned": {"3DPW": 50.95, "BlanketGen-3DPW": 52.46},
}
HISTOGRAM_BINS = 20
# Keypoint states in the page: outside the image, hidden by a body, visible, hidden by the blanket.
OUTSIDE, BODY, VISIBLE, BLANKET = 0, 1, 2, 3


class HtmlReportError(ValueError):
    """An output the page cannot be made from; names the file."""


def _rel(target: Path, start: Path) -> str:
    return Path(os.path.relpath(target, start)).as_posix()


def _person(a: dict) -> list:
    kp = np.asarray(a["keypoints"], dtype=np.float64).reshape(17, 3)
    blanket = set(a.get("hidden_by_blanket", []))
    state = [
        OUTSIDE if v <= 0 else VISIBLE if v == 2 else BLANKET if COCO17[k] in blanket else BODY
        for k, v in enumerate(kp[:, 2])
    ]
    flat = [x for k in range(17) for x in (round(float(kp[k, 0]), 1), round(float(kp[k, 1]), 1), state[k])]
    return [int(a.get("person_id", 0)), [round(float(b), 1) for b in a["bbox"]], flat]


def _frames(out: Path, page_dir: Path, source: Path | None) -> tuple[list, list, list[float]]:
    """Videos [split, sequence, video, augmented dir, original dir | None, width, height]
    and frames [video, frame, file, coverage, people] over every split's COCO json."""
    fmt = FORMATS["coco_keypoints"]
    videos: dict[tuple, int] = {}
    frames, coverages = [], []
    for path in sorted((out / "json").glob("coco_keypoints_*.json")):
        split = path.stem.removeprefix("coco_keypoints_")
        try:
            doc = fmt.read(path)
        except FormatError as err:
            raise HtmlReportError(str(err)) from None
        people: dict[int, list] = {}
        for a in doc.annotations:
            people.setdefault(a["image_id"], []).append(a)
            if a.get("blanket_coverage") is not None:
                coverages.append(float(a["blanket_coverage"]))
        for im in sorted(doc.images, key=lambda im: (im.get("video", ""), im.get("source_frame", 0))):
            folder, name = im["file_name"].rsplit("/", 1)
            orig = None
            if source is not None and im.get("source_sequence"):
                orig = _rel(source / "imageFiles" / im["source_sequence"], page_dir)
            key = (
                split,
                im.get("source_sequence", im.get("sequence", "?")),
                im.get("video", folder),
                folder,
                orig,
                im["width"],
                im["height"],
            )
            v = videos.setdefault(key, len(videos))
            covs = [
                float(a["blanket_coverage"]) for a in people.get(im["id"], []) if a.get("blanket_coverage") is not None
            ]
            cov = max(covs) if covs else im.get("blanket_coverage")  # the most covered person's (the video's subject)
            frames.append(
                [
                    v,
                    int(im.get("source_frame", 0)),
                    name,
                    None if cov is None else round(float(cov), 3),
                    [_person(a) for a in people.get(im["id"], [])],
                ]
            )
    video_rows = [
        [s, q, v, _rel(out / "imageFiles" / folder, page_dir), orig, w, h] for (s, q, v, folder, orig, w, h) in videos
    ]
    return video_rows, frames, coverages


def _sequences(report: dict, segments: list) -> list[dict]:
    rows = []
    for split, data in report["splits"].items():
        for name, s in data["sequences"].items():
            ended = [g for g in segments if g.split == split and g.sequence == name]
            rows.append(
                {
                    "split": split,
                    "sequence": name,
                    "frames_in": s["frames_in"],
                    "frames_written": s["frames_written"],
                    "kept_ratio": s["kept_ratio"],
                    "videos": s["videos"],
                    "dropped": s["dropped"],
                    "ended_by": s["ended_by"],
                    "coverage_mean": s["coverage_mean"],
                    "inside_rendered": s.get("inside_rendered"),
                    "segments": len(ended),
                }
            )
    return rows


def _baseline(path: Path | None, page_dir: Path) -> dict | None:
    if path is None or not (path / "baseline.json").exists():
        return None
    from blanketgen.annotate.people import read_json
    from blanketgen.hpe.baseline import table_rows

    data = read_json(path / "baseline.json")
    need = ("model", "split", "people", "miss_rate", "seconds_per_inference", "results")
    if not isinstance(data, dict) or any(k not in data for k in need):
        raise HtmlReportError(
            f"{path / 'baseline.json'}: not a baseline.json of this version (needs {', '.join(need)}); "
            "run blanketgen baseline again"
        )
    return {k: data[k] for k in ("model", "split", "people", "miss_rate", "seconds_per_inference")} | {
        "rows": table_rows(data["results"]),
        "plot": _rel(path / "baseline.png", page_dir) if (path / "baseline.png").exists() else None,
    }


def write_html_report(out: Path, baseline: Path | None = None) -> Path:
    """``OUT/report/index.html`` (written whole, then renamed); ``baseline``: a folder that
    ``blanketgen baseline`` wrote (default ``OUT/baseline`` when there is one)."""
    out = Path(out)
    try:
        report = FORMATS["report"].read(FORMATS["report"].file(out))
        seg = FORMATS["segments"].read(FORMATS["segments"].file(out))
    except FormatError as err:
        raise HtmlReportError(str(err)) from None
    page_dir = out / "report"
    source = Path(seg.pw3d_root) if seg.pw3d_root and Path(seg.pw3d_root, "imageFiles").is_dir() else None
    videos, frames, coverages = _frames(out, page_dir, source)
    counts, edges = np.histogram(coverages, bins=HISTOGRAM_BINS, range=(0.0, 1.0))
    base = _baseline(baseline if baseline is not None else out / "baseline", page_dir)
    data = {
        "title": f"BlanketGen output: {out.resolve().name}",
        "made": time.strftime("%Y-%m-%d %H:%M"),
        "out": str(out.resolve()),
        "source": str(source) if source else None,
        "totals": report["totals"],
        "dissertation": {
            **DISSERTATION,
            "kept_ratio": DISSERTATION["frames_kept"] / DISSERTATION["frames_generated"],
        },
        "table_6_1": TABLE_6_1,
        "sequences": _sequences(report, seg.segments),
        "histogram": {"edges": edges.round(3).tolist(), "counts": counts.tolist()},
        "baseline": base,
        "videos": videos,
        "frames": frames,
        "keypoints": list(COCO17),
        "skeleton": [[i - 1, j - 1] for i, j in COCO_SKELETON],
    }
    blob = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    html = TEMPLATE.read_text().replace("__BLANKETGEN_DATA__", blob)
    page_dir.mkdir(parents=True, exist_ok=True)
    from blanketgen.atomic import atomic_file

    with atomic_file(page_dir / "index.html") as fh:
        fh.write(html)
    return page_dir / "index.html"
