"""The quality-control gate, judged where physics forces the failure: forced scenes, which
every cloth backend must end with their reason, and artifact scenes, where a backend may
keep every frame as long as independent checks find its blanket within the limits.

    .venv/bin/python benchmarks/qc_reasons.py [--scenes sink,tunnel,apart,flick,slide,kick,lift]

Every scene starts from the demo's knee-bend body held still for the settling frames under
a 20 x 20 blanket (frame 0 is the settled pose), then moves it. Forced scenes, with the
reason every backend must give (docs/backends.md says why each is forced):

- ``sink`` -> blanket_fell_off: the body sinks through the mattress 0.1 m a frame;
- ``tunnel`` -> blanket_not_over_subject: the body sinks until its top is 3 cm under the
  mattress's top, then moves headward under it 0.1 m a frame, out of the blanket's area;
- ``apart`` -> cloth_overstretched: two bodies under one wide blanket move apart;
- ``flick`` -> body_too_fast: the body jumps 0.3 m a frame, judged before any cloth runs.

Artifact scenes (a solver may break down; a correct cloth need not): ``slide`` sideways
out from under the blanket 0.15 m a frame, ``kick`` (the raised hip flexes a further 100
degrees in 4 frames), ``lift`` (the body rises into the blanket 0.1 m a frame).

Each backend's frames go through simulate.qc.FrameQC as the runner's do; the kept
blankets are then checked with code QC does not decide with: winding numbers for vertices
inside a body or the bed (the bed as its own box mesh), brute-force depths, and every grid
edge against its rest length from the rest grid's quads.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from blanketgen.camera import Intrinsics
from blanketgen.config import BlanketGenConfig
from blanketgen.mesh.grid import quads_to_triangles
from blanketgen.mesh.inside import distance_to_mesh, inside
from blanketgen.scene.placement import ScenePlan, plan_scene
from blanketgen.simulate.base import BlanketInit, ClothJob, Collider
from blanketgen.simulate.qc import FrameQC
from blanketgen.simulate.quality import collider_speed_limit, max_body_speed
from blanketgen.simulate.registry import make_cloth
from blanketgen.simulate.segments import EndReason

FPS = 30.0
# ``tunnel``'s sinking speed (0.9 m/s): slow enough for a falling blanket to follow the body
# down (under gravity alone it lags by about v^2 / 2g, 4 cm), so it does not fall off first.
TUNNEL_SINK_M = 0.03
BODY_TOO_FAST = "body_too_fast"  # report.json's name for frames dropped before the cloth
FORCED = {
    "sink": EndReason.BLANKET_FELL_OFF.value,
    "tunnel": EndReason.BLANKET_NOT_OVER_SUBJECT.value,
    "apart": EndReason.CLOTH_OVERSTRETCHED.value,
    "flick": BODY_TOO_FAST,
}
ARTIFACT = ("slide", "kick", "lift")
SCENES = (*FORCED, *ARTIFACT)
# A camera wide enough to see the whole bed from 2 m: the coverage check's output camera.
K = Intrinsics(200.0, 200.0, 200.0, 200.0, 400, 400)
FRAMES = {"apart": 16}  # video frames after settling, 14 for the others (tunnel counts its own)


@dataclass(frozen=True)
class Body:
    """One posed body over the scene's frames: vertices (T, V, 3), faces, first-frame joints (24, 3)."""

    vertices: np.ndarray
    faces: np.ndarray
    joints: np.ndarray


@dataclass(frozen=True)
class Scene:
    """A cloth job and what quality control checks it against."""

    name: str
    job: ClothJob
    bodies: list[tuple[str, np.ndarray, np.ndarray]]  # (name, (T, V, 3), faces), the covered one first
    cameras: np.ndarray  # (T, 4, 4)

    @property
    def kind(self) -> str:
        return "forced" if self.name in FORCED else "artifact"


@dataclass(frozen=True)
class Outcome:
    """One scene on one backend: how its segment ended and what the independent checks found."""

    scene: str
    kind: str
    backend: str
    reason: str
    kept: int
    frames: int
    depth_raw_mm: float  # deepest solver vertex inside a body or the bed, before QC's projection
    depth_mm: float  # the same in the written (kept) blanket
    inside: int  # written vertex-frames inside a body or the bed
    p99_stretch: float  # the largest per-frame 99th-percentile edge stretch of the kept frames


def tunnel_sink_frames(vertices: np.ndarray, plan: ScenePlan) -> int:
    """Frames ``tunnel``'s body takes to sink (TUNNEL_SINK_M a frame) to 3 cm under the bed's top."""
    below = float(plan.bed.origin @ plan.normal - (np.asarray(vertices) @ plan.normal).min()) + 0.03
    return int(np.ceil(below / TUNNEL_SINK_M))


def tunnel_frames(vertices: np.ndarray, plan: ScenePlan) -> int:
    """Frames ``tunnel`` needs: the still frame, the sinking, then 0.1 m a frame headward
    until the body's last vertex is 0.1 m past the blanket's top edge."""
    u = plan.bed.axes[0]
    travel = float((plan.blanket_vertices @ u).max() - (np.asarray(vertices) @ u).min()) + 0.1
    return 2 + tunnel_sink_frames(vertices, plan) + int(np.ceil(travel / 0.1))


def config(scene: str, grid_quads: int, settle_frames: int) -> BlanketGenConfig:
    """The benchmark's config; ``apart`` has a blanket (and bed) wide enough for two bodies."""
    over: dict[str, object] = {"cloth.grid_quads": grid_quads, "schedule.settle_frames": settle_frames}
    if scene == "apart":
        over |= {"scene.blanket_size_m": (1.9, 2.4), "scene.bed_size_m": (2.2, 2.0)}
    return BlanketGenConfig().with_overrides(**over)


def build(scene: str, body: Body, E: np.ndarray, cfg: BlanketGenConfig) -> Scene:
    """Move ``body`` (already posed for the scene, T frames) as the scene says, and plan its bed and blanket."""
    verts = np.asarray(body.vertices, dtype=np.float64)
    plan = plan_scene(verts[:1], body.joints[None], E[:1], cfg.scene, cfg.cloth.grid_quads)
    if scene == "tunnel":  # a still body, for as many frames as it takes to leave the blanket
        T = tunnel_frames(verts[0], plan)
        verts, E = np.repeat(verts[:1], T, 0), np.repeat(E[:1], T, 0)
    T = len(verts)
    n, u, w = plan.normal, plan.bed.axes[0], plan.bed.axes[1]
    moving = np.maximum(np.arange(T) - 1, 0).astype(np.float64)[:, None, None]
    people = [verts]
    if scene == "sink":
        people = [verts + moving * 0.1 * n]
    elif scene == "lift":
        people = [verts - moving * 0.1 * n]
    elif scene in ("slide", "flick"):
        people = [verts + moving * (0.15 if scene == "slide" else 0.3) * w]
    elif scene == "tunnel":
        sinking = tunnel_sink_frames(verts[0], plan)
        down = np.minimum(moving, sinking) * TUNNEL_SINK_M * n
        along = np.maximum(moving - sinking, 0.0) * 0.1 * u
        people = [verts + down + along]
    elif scene == "apart":
        half = 0.5 * float(np.ptp(verts[0] @ w)) + 0.03
        people = [verts + (s * half + s * 0.05 * moving) * w for s in (-1.0, 1.0)]
    people = [p.astype(np.float32) for p in people]
    job = ClothJob(
        tuple(Collider(k, p, body.faces) for k, p in enumerate(people)),
        (BlanketInit(0, plan.blanket_vertices, plan.blanket_quads, cfg.scene.blanket_size_m),),
        plan,
        cfg.cloth,
        cfg.schedule.settle_frames,
        fps=FPS,
    )
    return Scene(scene, job, [(f"person_{k}", p, body.faces) for k, p in enumerate(people)], E)


def too_fast(sc: Scene) -> np.ndarray:
    """(T,) bool: frames into which a body moves faster than the collider shell can follow,
    as the runner judges it before simulating (30 Hz samples here)."""
    c = sc.job.settings
    limit = collider_speed_limit(c.collider_thickness_m, c.blender.collision_quality, FPS)
    return np.any([max_body_speed(v, 1.0 / FPS) > limit for _, v, _ in sc.bodies], axis=0)


def edge_stretch(blanket: np.ndarray, rest: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Every grid edge (each quad's four sides, shared ones once) over its rest length."""
    q = np.asarray(quads)
    e = np.sort(np.concatenate([q[:, [k, (k + 1) % 4]] for k in range(4)]), axis=1)
    e = np.unique(e, axis=0)
    rest_len = np.linalg.norm(rest[e[:, 0]] - rest[e[:, 1]], axis=1)
    return np.linalg.norm(blanket[e[:, 0]] - blanket[e[:, 1]], axis=1) / rest_len


def inside_depths(blanket: np.ndarray, meshes: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Depth (m) of each blanket vertex enclosed by any of the closed meshes (winding
    numbers), by brute-force distance to that mesh's triangles; 0 outside all."""
    depth = np.zeros(len(blanket))
    for v, f in meshes:
        hit = inside(blanket, v, f)
        if hit.any():
            depth[hit] = np.maximum(depth[hit], distance_to_mesh(blanket[hit], v, f))
    return depth


def bed_mesh(plan: ScenePlan) -> tuple[np.ndarray, np.ndarray]:
    """The bed as a closed triangle mesh, from its eight corners."""
    v, quads = plan.bed_box()
    return v, quads_to_triangles(quads)


def run(sc: Scene, backend: str) -> Outcome:
    """Simulate a scene on one backend through quality control, then check what it kept."""
    job, frames = sc.job, len(sc.cameras)
    if sc.name == "flick":  # judged before the cloth: the first too-fast frame ends the video
        fast = too_fast(sc)
        kept = int(np.argmax(fast)) if fast.any() else frames
        return Outcome(sc.name, sc.kind, backend, BODY_TOO_FAST if fast.any() else "none", kept, frames, 0, 0, 0, 0)
    cfg = BlanketGenConfig()
    check = FrameQC(cfg.qc, job.settings.blender.collision_distance_m, job.plan, sc.bodies, K=K, cameras=sc.cameras)
    raw: list[np.ndarray] = []
    written: list[np.ndarray] = []

    def on_frame(i: int, blankets: np.ndarray) -> bool:
        fixed = check.check(i, blankets[0])
        if fixed is None:
            return False
        check.commit()
        raw.append(np.array(blankets[0]))
        written.append(fixed)
        return True

    make_cloth(backend).simulate(job, on_frame)
    bed = bed_mesh(job.plan)
    rest, quads = job.blankets[0].rest_vertices, job.blankets[0].quads
    d_raw = d_out = 0.0
    n_in, p99 = 0, 0.0
    for i, (r, b) in enumerate(zip(raw, written, strict=True)):
        meshes = [(v[i], f) for _, v, f in sc.bodies] + [bed]
        d_raw = max(d_raw, float(inside_depths(r, meshes).max()))
        d = inside_depths(b, meshes)
        d_out, n_in = max(d_out, float(d.max())), n_in + int((d > 0).sum())
        p99 = max(p99, float(np.quantile(edge_stretch(b, rest, quads), 0.99)))
    reason = check.reason.value
    if reason == EndReason.END_OF_VALID_FRAMES and len(written) == frames:
        reason = "none"
    return Outcome(sc.name, sc.kind, backend, reason, len(written), frames, 1e3 * d_raw, 1e3 * d_out, n_in, p99)


def expected(o: Outcome) -> str:
    """Whether an outcome meets the gate: a forced scene ends with its reason; an artifact
    scene's kept frames pass the independent checks."""
    if o.kind == "forced":
        return "yes" if o.reason == FORCED[o.scene] else "NO"
    cfg = BlanketGenConfig().qc
    deepest = 1e3 * cfg.max_penetration_m
    fine = max(o.depth_raw_mm, o.depth_mm) <= deepest and o.p99_stretch <= cfg.max_stretch
    return "yes" if fine else "NO"


def knee_body(body_model, scene: str, frames: int) -> Body:
    """The demo's knee-bend body held at one pose (``kick``: its raised hip flexing)."""
    from blanketgen.runner.demo import knee_bend_poses

    poses = knee_bend_poses(32)[10:11].repeat(frames, 0)
    if scene == "kick":
        moving = np.maximum(np.arange(frames) - 1, 0)
        raised = 1 if poses[0, 3] < poses[0, 6] else 2  # the hip flexed more (more negative about X)
        poses[:, raised * 3] -= np.deg2rad(100.0) * np.clip(moving / 4.0, 0.0, 1.0)
    body = body_model.pose(poses, np.zeros(10), None, root_world=np.zeros((frames, 3)))
    return Body(body.vertices, body.faces, body.joints[0])


def table(rows: list[Outcome]) -> str:
    head = (
        "| scene | kind | backend | reason fired | frames kept | inside depth raw / written (mm) "
        "| written inside | p99 stretch | gate |\n|---|---|---|---|---|---|---|---|---|"
    )
    checks = "| {0.depth_raw_mm:.1f} / {0.depth_mm:.1f} | {0.inside} | {0.p99_stretch:.3f} "
    lines = [
        f"| {o.scene} | {o.kind} | {o.backend} | {o.reason} | {o.kept} of {o.frames} "
        + ("| - | - | - " if o.scene == "flick" else checks.format(o))  # flick: no cloth simulated
        + f"| {expected(o)} |"
        for o in rows
    ]
    return "\n".join([head, *lines])


def main() -> int:
    from blanketgen.body.anny_model import AnnyBody
    from blanketgen.plugins import registered
    from blanketgen.runner.demo import look_at

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--backends", default=",".join(sorted(registered("cloth"))))
    a = ap.parse_args()
    unknown = set(a.scenes.split(",")) - set(SCENES)
    if unknown:
        ap.error(f"--scenes: unknown {', '.join(sorted(unknown))}; allowed {', '.join(SCENES)}")
    body_model = AnnyBody()
    rows = []
    for scene in a.scenes.split(","):
        T = FRAMES.get(scene, 14)
        E = np.tile(look_at(np.array([0.0, 2.0, 0.45]), np.zeros(3), np.array([0.0, 0.0, 1.0])), (T, 1, 1))
        sc = build(scene, knee_body(body_model, scene, T), E, config(scene, 20, 24))
        for backend in a.backends.split(","):
            o = run(sc, backend)
            rows.append(o)
            print(f"{o.scene:7s} {o.backend:8s} kept {o.kept:3d} of {o.frames}, ended: {o.reason}", flush=True)
    print()
    print(table(rows))
    return 0 if all(expected(o) == "yes" for o in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
