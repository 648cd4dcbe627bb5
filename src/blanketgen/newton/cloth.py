"""newton's VBD cloth solver as a ClothSimulator (``cloth.backend: newton``).

The same job as Blender's cloth (simulate.base.ClothJob): every subject's deforming body
is a triangle-mesh collider whose vertices move at every solver step (linearly between
the job's body samples, with their velocities, so friction carries the blanket along),
the bed is a box, the plan's props (a pillow) static meshes, gravity points along the plan's normal, and the blankets start from
their rest grids and settle for ``settle_frames`` frames over the first pose.

The cloth settings (config.ClothConfig) are in VBD's units: the vertex mass is the mass per
area over the blanket's flat size, shared among its vertices; the membrane stiffness (tri_ke =
tri_ka) is ``stretch_stiffness_n_m``; bending (edge_ke) ``bend_stiffness_n``; the Coulomb
friction ``friction``; the particle radius ``collider_thickness_m``, so the blanket rests that
far off skin and bed as Blender's outer collider thickness keeps it. VBD converges per step,
so the solver runs many short steps of one iteration each (``cloth.newton.steps_per_frame``);
a segment whose bodies move further than ``cloth.newton.max_body_step_m`` a step (a walking
foot) takes a whole multiple of those steps (``steps_per_sample``) while its bodies move, and
the base steps while they stand still (settling).

warp compiles its kernels once per machine (cached under ~/.cache/warp); on CPU each kernel
runs on one thread, and each colour's particle solve is sliced over ``cloth.newton.cpu_threads``
(newton.threads); the same input gives the same bytes at any thread count.
"""

from __future__ import annotations

import logging

import numpy as np

from blanketgen.device import DeviceError
from blanketgen.newton import settings as vs
from blanketgen.newton.settings import base_steps, batch_conflict, step_multiple, steps_per_sample
from blanketgen.newton.threads import cpu_threads, sliced_particle_solve
from blanketgen.newton.worlds import Worlds
from blanketgen.silence import fd_silenced
from blanketgen.simulate.base import ClothJob, FrameCallback

log = logging.getLogger(__name__)


def _warp(device: str):
    """warp and newton, imported quietly (warp prints a banner and compiles on first use)."""
    with fd_silenced(1), fd_silenced(2):  # the banner, and a CUDA-driver note on machines without one
        import newton
        import warp as wp

        wp.config.log_level = wp.LOG_ERROR
        wp.init()
        if device != "cpu" and not wp.is_cuda_available():
            raise DeviceError(f"--device {device}: warp sees no CUDA GPU here; use --device cpu")
    return wp, newton


class NewtonCloth:
    """Drapes the blankets over the moving bodies with newton's VBD solver (warp kernels,
    CPU or CUDA)."""

    extra = "newton"  # the optional dependency group it needs

    def __init__(self, device: str = "cpu") -> None:
        self.device = device

    def simulate(self, job: ClothJob, on_frame: FrameCallback | None = None) -> np.ndarray:
        return self.simulate_batch([job], [on_frame])[0]

    def simulate_batch(
        self, jobs: list[ClothJob], callbacks: list[FrameCallback | None] | None = None
    ) -> list[np.ndarray]:
        """Several segments as separate worlds of one model, stepped together (what fills a
        GPU). They must share the body sample rate and the VBD settings, and each holds one
        blanket (VBD's blanket-blanket contact does not separate worlds). A segment whose
        callback stops it, or whose motion ends, stays in the model and is no longer read."""
        wp, newton = _warp(self.device)
        calls: list[FrameCallback | None] = list(callbacks) if callbacks is not None else [None] * len(jobs)
        if len(jobs) > 1 and (why := self.batch_conflict(jobs)) is not None:
            raise ValueError(why)
        dev = "cuda:0" if self.device == "cuda" else self.device
        threads = cpu_threads(jobs[0].settings.newton.cpu_threads) if self.device == "cpu" else 1
        with wp.ScopedDevice(dev), sliced_particle_solve(threads):
            return _run(Worlds(wp, newton, jobs), calls)

    @staticmethod
    def batch_conflict(jobs: list[ClothJob]) -> str | None:
        """Why these segments cannot be one model's worlds (None when they can)."""
        return batch_conflict(jobs)


def _run(worlds: Worlds, callbacks: list[FrameCallback | None]) -> list[np.ndarray]:
    """Steps every world from its first settling step to its last sample, reading each video frame's
    blankets into its callback; a world whose callback returns False is no longer read."""
    first = worlds.jobs[0]
    sub = first.substeps
    steps = steps_per_sample(first)  # the batch's, checked equal by batch_conflict
    base = base_steps(first)
    if steps > base:
        log.info(
            "bodies move up to %.0f mm a sample: %d solver steps a sample, not %d (cloth.newton.max_body_step_m)",
            1000 * first.furthest_move_m,
            steps,
            base,
        )
    if step_multiple(first) > vs.MAX_STEP_MULTIPLE:
        log.warning(
            "bodies move up to %.0f mm a sample: %.1f mm a step even at %dx the solver steps; the blanket "
            "may stretch (quality control cuts it then)",
            1000 * first.furthest_move_m,
            1000 * first.furthest_move_m / steps,
            vs.MAX_STEP_MULTIPLE,
        )
    rate = first.fps * sub  # body samples per second
    settle = [j.settle_frames * sub for j in worlds.jobs]
    samples = [len(j.colliders[0].vertices) for j in worlds.jobs]
    out: list[list[np.ndarray]] = [[] for _ in worlds.jobs]
    live = [True] * len(worlds.jobs)
    for f in range(max(s + n for s, n in zip(settle, samples, strict=True))):
        frame = [(max(0, min(f - s, n - 1)), f > s and f - s < n) for s, n in zip(settle, samples, strict=True)]
        # While no body moves (settling, or every motion over) the bodies' speed asks nothing:
        # the base steps keep the cloth converged as on a slow segment.
        now = steps if any(moving for _, moving in frame) else base
        dt = 1.0 / (rate * now)
        for s in range(now):
            for w, (i, moving) in enumerate(frame):
                prev = i - 1 if moving else i
                worlds.move_bodies(w, prev, i, (s + 1) / now, rate if moving else 0.0)
            worlds.state.clear_forces()
            worlds.solver.step(worlds.state, worlds.next, worlds.control, None, dt)
            worlds.state, worlds.next = worlds.next, worlds.state
        q = None
        for w in range(len(worlds.jobs)):
            i = f - settle[w]
            if not live[w] or i < 0 or i >= samples[w] or (i + 1) % sub:
                continue  # stopped, settling, ended, or a sample between two video frames
            q = worlds.state.particle_q.numpy() if q is None else q
            v = np.stack([q[a:b] for a, b in worlds.ranges[w]])
            live[w] = _keep(callbacks[w], i // sub, v)
            if live[w]:
                out[w].append(v)
        if not any(live):
            break
    return [
        np.stack(o) if o else np.zeros((0, len(j.blankets), len(j.blankets[0].rest_vertices), 3), np.float32)
        for o, j in zip(out, worlds.jobs, strict=True)
    ]


def _keep(on_frame: FrameCallback | None, k: int, v: np.ndarray) -> bool:
    """Whether the segment goes on after video frame k: the callback says, or else its blankets are finite."""
    if on_frame is not None:
        return on_frame(k, v)
    if not np.isfinite(v).all():
        log.warning("cloth produced NaN at video frame %d; stopping the segment", k)
        return False
    return True
