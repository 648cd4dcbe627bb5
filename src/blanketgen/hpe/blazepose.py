"""BlazePose (MediaPipe 0.10.21's legacy ``solutions.pose``), the default baseline model.

The only module that imports mediapipe. Its wheel ships the full landmark model
(``pose_landmark_full.tflite``, ``model_complexity=1``) and the person detector, so it runs
offline; complexities 0 and 2 download their models at run time and are refused here.

BlazePose finds one person per image, so it is run on one person's crop at a time
(hpe.models.crop). Its 33 landmarks map to COCO-17 by name (``COCO17_FROM_BLAZEPOSE``):
nose, eyes and ears are BlazePose's face points (its eye centres, not inner or outer
corners); shoulders, elbows, wrists, knees and ankles are its joint landmarks. Its hips are
points on the pelvis's side, not SMPL's hip joints (ours are SMPL's, see annotate.coco),
so the hips carry a systematic offset: read them per joint.
"""

from __future__ import annotations

import numpy as np

from blanketgen.silence import fd_silenced

# BlazePose landmark index of each COCO-17 keypoint, in COCO's order (nose, left eye, right
# eye, left ear, right ear, left/right shoulder, elbow, wrist, hip, knee, ankle). Left and
# right are the person's own in both.
COCO17_FROM_BLAZEPOSE = (0, 2, 5, 7, 8, 11, 12, 13, 14, 15, 16, 23, 24, 25, 26, 27, 28)
QUIET_CALLS = 3


class BlazePose:
    """Callable (RGB crop (H, W, 3) uint8) -> (17, 3) [x, y, score] in crop pixels, or None
    when its detector finds nobody. One TFLite graph, reused for every call."""

    def __init__(self, min_detection_confidence: float = 0.5) -> None:
        import mediapipe as mp

        with fd_silenced(2):  # TFLite's and MediaPipe's start-up notices, printed from C
            self._pose = mp.solutions.pose.Pose(
                static_image_mode=True,
                model_complexity=1,
                smooth_landmarks=False,
                enable_segmentation=False,
                min_detection_confidence=min_detection_confidence,
            )
        self._calls = 0  # the graph's threads log their start-up notices during the first few images

    def __call__(self, rgb: np.ndarray) -> np.ndarray | None:
        h, w = rgb.shape[:2]
        image = np.ascontiguousarray(rgb, dtype=np.uint8)
        if self._calls >= QUIET_CALLS:
            result = self._pose.process(image)
        else:
            with fd_silenced(2):
                result = self._pose.process(image)
            self._calls += 1
        if result.pose_landmarks is None:
            return None
        lm = result.pose_landmarks.landmark
        return np.array([[lm[i].x * w, lm[i].y * h, lm[i].visibility] for i in COCO17_FROM_BLAZEPOSE], dtype=np.float64)

    def close(self) -> None:
        self._pose.close()
