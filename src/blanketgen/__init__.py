"""BlanketGen: physically simulated blankets over mocap subjects, with exact ground truth.

Pipeline, one package per stage: datasets (readers) -> body (models) -> scene (placement)
-> simulate (cloth) -> render -> composite -> annotate, driven by runner and cli.
Blender is imported only in ``blanketgen.blender``.
"""

__version__ = "0.1.0"
