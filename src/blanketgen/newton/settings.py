"""How a ClothJob's backend-neutral cloth settings (config.ClothConfig, whose units are
VBD's) and ``cloth.newton`` become newton VBD's (plain numpy, no warp): the particle mass, the
inflated hands and feet, the solver steps, and which segments can share one model.
newton.worlds builds the model from these."""

from __future__ import annotations

import math

import numpy as np

from blanketgen.simulate.base import BlanketInit, ClothJob

# Settings the whole model takes from its first world (a batch's segments must share them);
# mass, stiffness, bending and gravity are per world. The step count (steps_per_sample) is compared
# itself: segments of unequal step limits that come to the same count share a model.
MODEL_WIDE = ("newton.steps_per_frame", "newton.iterations", "newton.contact_ke", "friction", "collider_thickness_m")
AABB_MARGIN_M = 0.1  # a moving body's broad-phase box: its extent over the whole segment, widened by this
# The hands and feet (Collider.thin) are a second shape whose surface is inflated: VBD keeps the
# blanket's vertices, not its triangles, off a body, so a toe or finger thinner than the vertex
# spacing (2.5 cm at 75 x 75, 6 cm at the synth preset's 30 x 30) poked through the middle of a
# triangle. The inflation is EXTREMITY_MARGIN_M (vertices then keep 3 cm from them, the
# collider shell included); the feet's (Collider.feet) is also, with the shell, at least half
# the grid's widest cell diagonal, so that no triangle spans a toe tip with all three corners
# clear of it. The hands keep EXTREMITY_MARGIN_M: hands inflated as wide as the feet can hold a
# heavy blanket off the body and throw it off the bed (docs/validation.md).
EXTREMITY_MARGIN_M = 0.015
# The feet's inflation stops here (reached below ~20 x 20): wider feet would stand far off
# the body, and the inflated shape must stay inside the body's broad-phase box (AABB_MARGIN_M).
FEET_MARGIN_MAX_M = 0.05
# The most steps_per_sample multiplies the steps by: bodies past 4 x 24 x 2.5 mm = 0.24 m a frame
# at 30 Hz (7 m/s) are cut as too fast by quality control anyway (simulate.quality.collider_speed_limit,
# 6.75 m/s), and a pose glitch in one frame must not make a whole long segment cost 10x.
MAX_STEP_MULTIPLE = 4


def particle_mass(job: ClothJob, init: BlanketInit) -> float:
    """Each of the blanket's vertices' share of its mass: the mass per area over its flat size."""
    size = init.size_m
    return job.settings.mass_per_area_kg_m2 * (size[0] * size[1]) / len(init.rest_vertices)


def setting(job: ClothJob, dotted: str) -> object:
    """A ``cloth.*`` field of the job's settings by its dotted name below ``cloth``."""
    node: object = job.settings
    for part in dotted.split("."):
        node = getattr(node, part)
    return node


def feet_margin(job: ClothJob) -> float:
    """The feet's inflation for this job's blankets (see EXTREMITY_MARGIN_M)."""
    widest = 0.0
    for init in job.blankets:
        v = np.asarray(init.rest_vertices, dtype=np.float64)[np.asarray(init.quads)]  # (Q, 4, 3)
        diagonals = np.linalg.norm(v[:, [0, 1]] - v[:, [2, 3]], axis=-1)
        widest = max(widest, float(diagonals.max(initial=0.0)))
    return min(max(EXTREMITY_MARGIN_M, 0.5 * widest - job.settings.collider_thickness_m), FEET_MARGIN_MAX_M)


def steps_per_sample(job: ClothJob) -> int:
    """Solver steps between two body samples: ``cloth.newton.steps_per_frame``'s share, times
    the smallest whole number (at most MAX_STEP_MULTIPLE) that keeps the job's fastest body
    vertex within ``cloth.newton.max_body_step_m`` a step (docs/validation.md gives the
    measurements behind it)."""
    return base_steps(job) * min(step_multiple(job), MAX_STEP_MULTIPLE)


def step_multiple(job: ClothJob) -> int:
    """The multiple of the base steps the bodies' speed asks for, before the cap."""
    limit = job.settings.newton.max_body_step_m
    if limit <= 0.0:
        return 1
    return max(1, math.ceil(job.furthest_move_m / (base_steps(job) * limit)))


def base_steps(job: ClothJob) -> int:
    """``cloth.newton.steps_per_frame``'s share of a body sample, before the speed's multiple."""
    return max(1, math.ceil(job.settings.newton.steps_per_frame / job.substeps))


def batch_conflict(jobs: list[ClothJob]) -> str | None:
    """Why these segments cannot be one model's worlds (None when they can): the model's
    step, contact and gap settings (MODEL_WIDE) are segment 0's for every world."""
    first = jobs[0]
    for k, j in enumerate(jobs):
        if len(j.blankets) != 1:
            return f"batched segment {k}: {len(j.blankets)} blankets; batch only one-blanket segments"
        if (j.fps * j.substeps, j.substeps) != (first.fps * first.substeps, first.substeps):
            return f"batched segment {k}: its body sample rate differs from segment 0's"
        if j.settle_frames != first.settle_frames:  # the worlds settle (at the base steps) together
            return f"batched segment {k}: {j.settle_frames} settling frames, segment 0's {first.settle_frames}"
        differ = [f for f in MODEL_WIDE if setting(j, f) != setting(first, f)]
        if differ:
            return f"batched segment {k}: cloth.{', cloth.'.join(differ)} differ from segment 0's"
    steps = [steps_per_sample(j) for j in jobs]
    for k, n in enumerate(steps):
        if n != steps[0]:
            return (
                f"batched segment {k}: its bodies' speed takes {n} solver steps a body sample, segment 0's "
                f"{steps[0]} (cloth.newton.max_body_step_m)"
            )
    return None
