"""Wall seconds per stage, and frames through each, for the run report and benchmarks."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field


@dataclass
class StageTimes:
    seconds: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    frames: dict[str, int] = field(default_factory=lambda: defaultdict(int))

    def add(self, stage: str, seconds: float, frames: int) -> None:
        self.seconds[stage] += seconds
        self.frames[stage] += frames

    def per_frame(self) -> dict[str, float]:
        return {k: self.seconds[k] / max(1, self.frames[k]) for k in self.seconds}
