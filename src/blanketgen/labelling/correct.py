"""What the correction page does to an annotation, apart from HTTP: a frame's keypoints as
json, a drag (a keyframe, re-carried by flow to the neighbouring frames, as one undoable
edit), the "under the blanket" toggle, undo, the next low-confidence frame, and the frame
image. One lock serialises everything: the store's one connection and the video decoder
are not to be shared between threads."""

from __future__ import annotations

import io
import math
import threading
from collections import OrderedDict
from typing import Any

import numpy as np

from blanketgen.body.joints import COCO17, COCO_SKELETON
from blanketgen.labelling.recording import Recording
from blanketgen.labelling.store import JOINTS, AnnotationStore, Keypoint, Source

LOW_CONFIDENCE = 0.5  # the default threshold of "next low-confidence frame"
JPEG_QUALITY = 90
IMAGE_CACHE = 32  # encoded frames kept: stepping back and forth re-reads none


class CorrectionError(ValueError):
    """A request the annotation cannot take (no such frame or joint, a point off the image)."""


class Correction:
    """The page's operations on one open store and its recording."""

    def __init__(self, store: AnnotationStore, recording: Recording, threshold: float = LOW_CONFIDENCE) -> None:
        if not 0.0 <= threshold <= 1.0:
            raise CorrectionError(f"threshold must be in [0, 1], got {threshold}")
        self.store = store
        self.recording = recording
        self.threshold = threshold
        self.width, self.height = recording.size
        self._lock = threading.Lock()
        self._images: OrderedDict[int, bytes] = OrderedDict()

    def info(self) -> dict[str, Any]:
        """What the page needs once: the recording's size and frame count, the joints, the skeleton
        (0-based pairs), the threshold and the file names."""
        return {
            "frames": self.store.frames,
            "width": self.width,
            "height": self.height,
            "fps": self.recording.fps,
            "joints": list(COCO17),
            "skeleton": [[a - 1, b - 1] for a, b in COCO_SKELETON],
            "threshold": self.threshold,
            "annotation": self.store.path.name,
            "recording": self.recording.path.name,
            "sources": [str(s) for s in Source],
        }

    def frame(self, i: int) -> dict[str, Any]:
        """Frame i's keypoints (x, y null where never placed) and the progress."""
        self._check_frame(i)
        with self._lock:
            return self._frame(i)

    def show(self, i: int) -> dict[str, Any]:
        """The page shows frame i: it counts as reviewed."""
        self._check_frame(i)
        with self._lock:
            self.store.mark_reviewed(i)
            return self._frame(i)

    def move(self, frame: int, joint: int, x: float, y: float) -> dict[str, Any]:
        """A person dropped the joint at (x, y): a keyframe (source manual, confidence 1, its hidden
        flag kept), then flow re-carries the joint to the frames up to the neighbouring keyframes
        (the store undoes the two together); -> the frame, and "carried": how many frames flow moved."""
        from blanketgen.labelling.flow import repropagate

        self._check_frame(frame)
        self._check_joint(joint)
        if not (math.isfinite(x) and math.isfinite(y) and 0 <= x <= self.width and 0 <= y <= self.height):
            raise CorrectionError(f"({x}, {y}) is off the {self.width}x{self.height} image")
        with self._lock:
            old = self.store.keypoint(frame, joint)
            place = Keypoint(frame, joint, float(x), float(y), 1.0, Source.MANUAL, old.hidden if old else False)
            self.store.edit([place], kind="move")
            carried = repropagate(self.store, self.recording, frame, joint)
            return {**self._frame(frame), "carried": carried}

    def set_hidden(self, frame: int, joint: int, hidden: bool) -> dict[str, Any]:
        """The joint is (not) under the blanket from this frame on: this frame and the following
        ones that had this frame's old state take the new one, as one edit."""
        self._check_frame(frame)
        self._check_joint(joint)
        with self._lock:
            p = self.store.points(range(frame, self.store.frames))
            run = p.hidden[:, joint]
            placed = np.isfinite(p.xy[:, joint]).all(axis=1)
            if not placed[0]:
                raise CorrectionError(f"frame {frame}: {COCO17[joint]} is not placed yet; drag it onto the image first")
            n = 1
            while n < len(run) and run[n] == run[0] and placed[n]:
                n += 1
            if bool(run[0]) != hidden:
                changes = [
                    Keypoint(
                        frame + k,
                        joint,
                        float(p.xy[k, joint, 0]),
                        float(p.xy[k, joint, 1]),
                        float(p.confidence[k, joint]),
                        Source(p.source[k, joint]),
                        hidden,
                    )
                    for k in range(n)
                ]
                self.store.edit(changes, kind="hidden")
            return self._frame(frame)

    def undo(self) -> dict[str, Any]:
        """Reverts the newest edit; -> {"frame": the frame it was made on, "points": that frame},
        or {"frame": None, "undone": whether an edit was reverted all the same (one that only
        placed keypoints nowhere before), "progress"}."""
        with self._lock:
            before = self.store.progress()["corrections"]
            restored = self.store.undo()
            if not restored:
                progress = self.store.progress()
                return {"frame": None, "undone": progress["corrections"] < before, "progress": progress}
            f = restored[0].frame
            return {"frame": f, "points": self._frame(f)}

    def next_low(self, frame: int, step: int = 1) -> int | None:
        """The next frame after ``frame`` (before it, step -1; wrapping around) holding a keypoint
        below the threshold, or None when no frame does."""
        self._check_frame(frame)
        with self._lock:
            return self.store.next_below(frame, self.threshold, step)

    def image(self, i: int) -> bytes:
        """Frame i as JPEG."""
        from PIL import Image

        self._check_frame(i)
        with self._lock:
            data = self._images.get(i)
            if data is None:
                buf = io.BytesIO()
                Image.fromarray(self.recording.read(i)).save(buf, format="JPEG", quality=JPEG_QUALITY)
                data = self._images[i] = buf.getvalue()
                if len(self._images) > IMAGE_CACHE:
                    self._images.popitem(last=False)
            else:
                self._images.move_to_end(i)
            return data

    def _frame(self, i: int) -> dict[str, Any]:
        p = self.store.points(range(i, i + 1))
        xy = [[None, None] if math.isnan(a) or math.isnan(b) else [round(a, 2), round(b, 2)] for a, b in p.xy[0]]
        return {
            "frame": i,
            "xy": xy,
            "confidence": [round(float(c), 3) for c in p.confidence[0]],
            "source": [str(s) for s in p.source[0]],
            "hidden": [bool(h) for h in p.hidden[0]],
            "progress": self.store.progress(),
        }

    def _check_frame(self, i: int) -> None:
        if not 0 <= i < self.store.frames:
            raise CorrectionError(f"no frame {i}: the recording has frames 0-{self.store.frames - 1}")

    @staticmethod
    def _check_joint(j: int) -> None:
        if not 0 <= j < JOINTS:
            raise CorrectionError(f"no joint {j}: COCO-17 joints are 0-{JOINTS - 1}")
