"""``blanketgen annotate prior``: the first guess at every keypoint of a recording, before a
person corrects it.

1. The pose model on every frame (COCO-17 keypoints and confidences).
2. Optical flow carries each joint forward and backward from the frames where the model is
   sure of it into the frames where it is not (labelling.flow.propagate).
3. With a twin (the blanket-free recording of the same movement): its keypoints, aligned in
   time and registered by the visible joints (labelling.twin), for the joints the blanket
   covers, where they are surer than what flow carried.

A joint the model is not sure of is marked hidden (under the blanket); every keypoint keeps
its source and confidence."""

from __future__ import annotations

import csv
import json
import logging
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from blanketgen.hpe.models import PoseModel
from blanketgen.labelling.flow import propagate
from blanketgen.labelling.recording import Recording, RecordingError
from blanketgen.labelling.store import JOINTS, AnnotationStore, Points, Source
from blanketgen.labelling.twin import Tempo, TwinError, transfer

log = logging.getLogger(__name__)

THRESHOLD = 0.5  # model confidence at or above which a joint counts as seen
TWIN_CONF = 0.6  # a transferred keypoint's confidence, times the twin model's own there


class PriorError(ValueError):
    """Input the prior cannot be made from: the message names the file or the option."""


def detect(
    recording: Recording, model: PoseModel, spec: str, step: Callable[[], None] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The model on every frame, given the whole frame as the person's box (one person in
    bed fills the view) -> xy (T, 17, 2) px, confidence (T, 17); NaN, 0 where it finds nobody."""
    t = len(recording)
    xy, conf = np.full((t, JOINTS, 2), np.nan), np.zeros((t, JOINTS))
    w, h = recording.size
    for i in range(t):
        kp = model(recording.read(i), (0.0, 0.0, float(w), float(h)))
        if kp is not None:
            kp = np.asarray(kp, dtype=np.float64)
            if kp.shape != (JOINTS, 3):
                raise PriorError(f"--model {spec}: gave shape {kp.shape} on frame {i}, expected (17, 3) [x, y, score]")
            xy[i], conf[i] = kp[:, :2], np.clip(np.nan_to_num(kp[:, 2]), 0.0, 1.0)
        if step is not None:
            step()
    return xy, conf


@dataclass
class Prior:
    """A recording's prior and how it was made (what the store's meta records)."""

    points: Points
    facts: dict = field(default_factory=dict)


def _filled(xy: np.ndarray) -> np.ndarray:
    """Keypoints no source placed (the model found nobody, flow had nothing to carry): the
    joint's nearest known position in time, or the frame's middle when it is never known,
    so a person has something to drag."""
    out = xy.copy()
    t = len(xy)
    for k in range(xy.shape[1]):
        known = np.flatnonzero(np.isfinite(xy[:, k]).all(axis=1))
        if not len(known):
            continue
        nearest = known[np.abs(np.arange(t)[:, None] - known[None, :]).argmin(axis=1)]
        out[:, k] = xy[nearest, k]
    return out


def make_prior(
    recording: Recording,
    xy: np.ndarray,
    confidence: np.ndarray,
    twin: tuple[np.ndarray, np.ndarray, float] | None = None,
    tempo: tuple[Tempo, Tempo] | None = None,
    offset: float = 0.0,
    threshold: float = THRESHOLD,
    flow: bool = True,
) -> Prior:
    """The model's keypoints (xy (T, 17, 2), confidence (T, 17)) of ``recording``, carried by
    flow (unless ``flow`` is off) and, with ``twin`` (its model keypoints, confidence and
    fps), completed from the twin for the joints the model does not see."""
    seen = (confidence >= threshold) & np.isfinite(xy).all(axis=2)
    source = np.full(confidence.shape, str(Source.MODEL), dtype=object)
    out_xy, out_c = xy.copy(), np.where(np.isfinite(xy).all(axis=2), confidence, 0.0)
    facts: dict = {"threshold": threshold}
    if flow:
        out_xy, out_c, carried = propagate(recording, xy, confidence, threshold)
        source[carried] = str(Source.FLOW)
    if twin is not None:
        twin_xy, twin_c, twin_fps = twin
        tr = transfer(out_xy, out_c, twin_xy, twin_c, threshold, recording.fps, twin_fps, tempo, offset)
        t_conf = TWIN_CONF * tr.confidence
        use = ~seen & (t_conf > out_c) & np.isfinite(tr.xy).all(axis=2)
        out_xy[use], out_c[use], source[use] = tr.xy[use], t_conf[use], str(Source.TWIN)
        facts.update(
            alignment=tr.method,
            aligned_on=[int(j) for j in tr.joints],
            twin_frames=[round(float(f), 2) for f in tr.twin_frame],
        )
    lost = ~np.isfinite(out_xy).all(axis=2)
    out_xy = _filled(out_xy)
    out_xy[~np.isfinite(out_xy).all(axis=2)] = np.array(recording.size, float) / 2
    out_c[lost] = 0.0
    facts["sources"] = {str(s): int((source == str(s)).sum()) for s in Source if s != Source.MANUAL}
    return Prior(Points(out_xy, out_c, source, ~seen), facts)


def read_tempo(plan: Path, names: tuple[str, str]) -> tuple[Tempo, Tempo]:
    """Both recordings' timing from a recording plan: synth's ``recordings.json`` (name ->
    {bpm, ...}) or ``blanketgen protocol plan``'s CSV (columns name, bpm); a recording's
    first beat is its ``first_beat_s`` where the plan has one, else its start (synth's)."""
    try:
        if plan.suffix.lower() == ".csv":
            with open(plan, newline="") as fh:
                rows = {r["name"]: r for r in csv.DictReader(fh) if "name" in r}
        else:
            rows = json.loads(plan.read_text())
    except (OSError, ValueError, KeyError) as err:
        raise PriorError(f"--plan {plan}: cannot read it as a recording plan ({err})") from None
    out = []
    for name in names:
        row = rows.get(name) if isinstance(rows, dict) else None
        if not isinstance(row, dict) or "bpm" not in row:
            raise PriorError(f"--plan {plan}: no recording named {name} with a bpm")
        try:
            out.append(Tempo(float(row["bpm"]), float(row.get("first_beat_s") or 0.0)))
        except (TypeError, ValueError):
            raise PriorError(f"--plan {plan}: recording {name}'s bpm or first_beat_s is not a number") from None
    return out[0], out[1]


def recording_name(path: Path) -> str:
    """What a plan calls a recording: its folder's or file's name without the suffix."""
    return path.name if path.is_dir() else path.stem


def open_twin(twin_path: Path, recording: Recording) -> Recording:
    """The twin, refused when missing, empty, or of another frame size than the recording."""
    try:
        twin = Recording.open(twin_path)
    except RecordingError as err:
        raise PriorError(f"--twin {err}") from None
    if twin.size != recording.size:
        twin.close()
        raise PriorError(
            f"--twin {twin_path}: frames of {twin.size[0]}x{twin.size[1]} px, the recording {recording.path}'s are "
            f"{recording.size[0]}x{recording.size[1]}; a twin must come from the same camera set-up"
        )
    return twin


def write_prior(out: Path, recording: Recording, prior: Prior, facts: dict) -> None:
    """The prior as a new annotation file, written beside ``out`` and moved into place once
    complete (an interrupted run leaves no half file under the name)."""
    tmp = out.with_name(f".{out.name}.partial")
    for p in (tmp, Path(f"{tmp}-wal"), Path(f"{tmp}-shm")):
        p.unlink(missing_ok=True)
    w, h = recording.size
    meta = {
        "recording": str(recording.path.resolve()),
        "name": recording_name(recording.path),
        "frames": len(recording),
        "width": w,
        "height": h,
        "fps": recording.fps,
        "frame_names": [recording.name(i) for i in range(len(recording))],
        **facts,
        **prior.facts,
    }
    with AnnotationStore.create(tmp, meta) as store:
        store.write_points(prior.points)
    os.replace(tmp, out)


def check_out(out: Path) -> None:
    if out.exists():
        raise PriorError(f"--out {out}: already exists; annotate into another file or remove it first")


def twin_error(twin_path: Path, err: TwinError) -> PriorError:
    return PriorError(f"--twin {twin_path}: {err}")
