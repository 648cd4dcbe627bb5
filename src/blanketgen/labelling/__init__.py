"""Semi-automatic annotation of real in-bed recordings (``blanketgen annotate``): a pose-model
prior carried by optical flow and the blanket-free twin, corrected by a person, stored per
recording in SQLite and exported as COCO keypoints."""
