"""anny's joints against SMPL's, on poses from the demo, 3DPW-like standing and walking,
samples across SMPL's joint ranges and the 8 BlanketSet movements.

    .venv/bin/python benchmarks/body_fit.py [--frames N] [--smpl-dir DIR]

The reference joints are SMPL forward kinematics (body.skeleton) of each pose on a rest
skeleton: SMPL's neutral one, a short (x0.88) and a tall (x1.10) subject, and, with
``--smpl-dir``, the skeleton of the user's SMPL neutral file. For each, anny is fitted to
those joints as the augment job fits it, and its posed joints are compared with them:

- "own skeleton": anny's phenotype fitted and its segments turned onto the subject's,
  its bones and mesh not moved (what the residual of the fit looks like in motion);
- "fitted": the body the pipeline uses (bones and mesh moved onto the subject's joints).

Gate for the default body: mean <= 15 mm, 95th percentile <= 40 mm, all joints,
all sets. Also printed: the fitted phenotype, how far the mesh was moved (best common
translation removed) and how much that stretched its edges; and the shape fit beyond the
skeleton (gender, weight, muscle) to a surface: anny's own of known builds, and with
``--smpl-dir`` SMPL's meshes, before and after (``shape_fits``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from blanketgen.body.anny_model import AnnyBody
from blanketgen.body.skeleton import SMPL_NEUTRAL_REST, forward_kinematics
from blanketgen.runner.demo import knee_bend_poses
from blanketgen.study.movements import MOVEMENT_KEYS, movement_poses, sampled_poses
from blanketgen.study.protocol import MOVEMENTS


def walking(n: int, fps: float = 30.0) -> np.ndarray:
    """Upright walking at ~1 step/s: hips +-25 deg, knees up to 60 deg in swing, arms swinging."""
    phase = 2 * np.pi * np.arange(n) / fps
    p = np.zeros((n, 24, 3))
    p[:, 0, 1] = 0.3 * np.sin(0.2 * phase)  # slowly turning
    p[:, 1, 0], p[:, 2, 0] = -0.45 * np.sin(phase), 0.45 * np.sin(phase)
    p[:, 4, 0] = 0.5 * (1 + np.sin(phase + 1.2))
    p[:, 5, 0] = 0.5 * (1 - np.sin(phase + 1.2))
    p[:, 16, 2], p[:, 17, 2] = -1.2, 1.2
    p[:, 16, 1], p[:, 17, 1] = 0.3 * np.sin(phase), 0.3 * np.sin(phase)
    p[:, 18, 1], p[:, 19, 1] = -0.3, 0.3
    return p.reshape(n, 72)


def standing(n: int, seed: int = 0) -> np.ndarray:
    """3DPW-like standing: small random joint angles, a slow knee and elbow (the tests' fixtures)."""
    rng = np.random.default_rng(seed)
    p = np.tile(rng.normal(0, 0.05, 72), (n, 1))
    p[:, :3] = 0.0
    p[:, 12] += 0.02 * np.arange(n)
    p[:, 18 * 3 + 1] -= 0.02 * np.arange(n)
    return p


def pose_sets(frames: int) -> dict[str, np.ndarray]:
    sets = {
        "demo knee bend": knee_bend_poses(frames),
        "standing (fixtures)": standing(frames),
        "walking": walking(frames),
        "sampled ranges": sampled_poses(frames),
    }
    for m in MOVEMENT_KEYS:
        sets[f"BlanketSet {m} {MOVEMENTS[m]}"] = movement_poses(m, frames, timing_s=0.5)
    return sets


def errors_mm(body: AnnyBody, poses: np.ndarray, rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    trans = np.zeros((len(poses), 3))
    joints = forward_kinematics(poses, trans, rest)
    fit = body.fit(rest)
    root = joints[:, 0]
    own = body.pose_fitted(body.unfitted(fit), poses, root).joints
    fitted = body.pose(poses, np.zeros(10), trans, joints_world=joints).joints
    return (1000 * np.linalg.norm(own - joints, axis=-1), 1000 * np.linalg.norm(fitted - joints, axis=-1))


def stats(e: np.ndarray) -> str:
    return f"{e.mean():6.1f} {np.percentile(e, 95):6.1f} {e.max():6.1f}"


KNOWN_BUILDS = (
    {"gender": 0.2, "weight": 0.8, "muscle": 0.3},
    {"gender": 0.9, "weight": 0.3, "muscle": 0.7},
    {"gender": 0.5, "weight": 0.5, "muscle": 0.5},
)


def shape_fits(body: AnnyBody, smpl_dir: Path | None) -> None:
    """anny's shape beyond the skeleton fitted to a surface (chamfer in the zero pose, mm):
    anny surfaces of known builds (every other vertex), which the fit must find again; and
    with ``smpl_dir`` SMPL's own meshes (each gender file there; betas 0 and +-2 on the first
    two), before (skeleton fit only) and after."""
    from blanketgen.body.anny_fit import SURFACE_PHENOTYPES, conform

    rest = SMPL_NEUTRAL_REST - SMPL_NEUTRAL_REST[0]
    plain = body.fit(rest)
    print("\nshape fit to a surface (chamfer, zero pose): anny builds of known phenotype")
    for known in KNOWN_BUILDS:
        built = conform(body, {**plain.phenotype, **known}, rest)
        surface = body.zero_pose_vertices(built)[::2]
        t = time.perf_counter()
        fit = body.fit(rest, surface)
        took = time.perf_counter() - t
        found = {k: fit.phenotype[k] for k in SURFACE_PHENOTYPES}
        print(
            f"  known {known} -> found {found}; {1000 * body.surface_chamfer_m(plain, surface):.1f} mm -> "
            f"{1000 * body.surface_chamfer_m(fit, surface):.1f} mm ({took:.1f} s)"
        )
    if smpl_dir is None:
        print("  (SMPL's own meshes: give --smpl-dir)")
        return
    from blanketgen.body.smpl_file import GENDERS, SmplFileError, find_smpl_file
    from blanketgen.body.smpl_model import SmplBody

    smpl = SmplBody(smpl_dir)
    print(f"shape fit to SMPL's meshes ({smpl_dir}):")
    for gender in GENDERS:
        try:
            find_smpl_file(smpl_dir, gender)
        except SmplFileError:
            continue
        for k, b in ((0, 0.0), (0, 2.0), (0, -2.0), (1, 2.0), (1, -2.0)):
            betas = np.zeros(10)
            betas[k] = b
            surface, joints = smpl.zero_pose(betas, gender)
            t = time.perf_counter()
            before, after = body.fit(joints), body.fit(joints, surface)
            took = time.perf_counter() - t
            print(
                f"  {gender:8s} beta{k} {b:+.0f}: {1000 * body.surface_chamfer_m(before, surface):.1f} mm -> "
                f"{1000 * body.surface_chamfer_m(after, surface):.1f} mm, {after.phenotype} ({took:.1f} s)"
            )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60, help="frames per pose set (default 60)")
    ap.add_argument("--smpl-dir", type=Path, help="also fit to the skeleton of this folder's SMPL neutral file")
    args = ap.parse_args()
    t0 = time.perf_counter()
    body = AnnyBody()
    print(f"anny built in {time.perf_counter() - t0:.1f} s")
    skeletons = {
        "SMPL neutral": SMPL_NEUTRAL_REST,
        "short x0.88": SMPL_NEUTRAL_REST * 0.88,
        "tall x1.10": SMPL_NEUTRAL_REST * 1.10,
    }
    if args.smpl_dir:
        from blanketgen.body.smpl_model import SmplBody

        skeletons["SMPL file"] = (
            SmplBody(args.smpl_dir).pose(np.zeros((1, 72)), np.zeros(10), np.zeros((1, 3))).joints[0]
        )
    sets = pose_sets(args.frames)
    gate_ok = True
    for name, rest in skeletons.items():
        t = time.perf_counter()
        fit = body.fit(rest)
        strain = np.abs(fit.edge_strain)
        default = 1000 * body.skeleton_residual({k: 0.5 for k in fit.phenotype}, rest)
        print(
            f"\n{name}: anny's default phenotype is off the subject's skeleton by {default.mean():.1f} mm mean, "
            f"{default.max():.1f} max (segments turned onto the subject's, best translation removed)"
        )
        print(
            f"{name}: fitted {fit.phenotype} in {time.perf_counter() - t:.2f} s; own skeleton off the subject's by "
            f"{1000 * fit.residual_m.mean():.1f} mm mean, {1000 * fit.residual_m.max():.1f} max; mesh moved "
            f"p95 {1000 * np.percentile(fit.mesh_shift_m, 95):.1f} mm, max {1000 * fit.mesh_shift_m.max():.1f} mm; edge "
            f"length change p95 {100 * np.percentile(strain, 95):.0f} %, p99 {100 * np.percentile(strain, 99):.0f} %, "
            f"max {100 * strain.max():.0f} %"
        )
        print(f"{'pose set':34s} {'own skeleton (mm)':>20s}   {'fitted (mm)':>20s}")
        print(f"{'':34s} {'mean    p95    max':>20s}   {'mean    p95    max':>20s}")
        every = []
        for label, poses in sets.items():
            own, fitted = errors_mm(body, poses, rest)
            every.append(fitted)
            print(f"{label:34s} {stats(own):>20s}   {stats(fitted):>20s}")
        allf = np.concatenate(every)
        ok = allf.mean() <= 15.0 and np.percentile(allf, 95) <= 40.0
        gate_ok &= ok
        print(f"{'all':34s} {'':>20s}   {stats(allf):>20s}   gate (mean <= 15, p95 <= 40): {'met' if ok else 'MISSED'}")
        per_joint = allf.reshape(-1, 24).mean(0)
        print("per joint mean (mm):", " ".join(f"{v:.0f}" for v in per_joint))
    shape_fits(body, args.smpl_dir)
    print(f"\ngate {'met' if gate_ok else 'MISSED'} on every skeleton; {time.perf_counter() - t0:.0f} s in all")
    return 0 if gate_ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
