"""The augmentation job: every sequence -> generated videos -> a drop-in 3DPW root.

Per subject and per run of frames with a usable camera, videos follow one another (the
seed's restart rule with its overlap bug fixed, simulate.segments): each video is one
*segment*. A segment is simulated once (one task), then rendered in chunks of frames
(tasks that may run in parallel, on other machines). The next segment of the same run can
start simulating as soon as the previous simulation has ended, while its frames render.

Every task has an id derived from (split, sequence, subject, start frame, config hash)
and is idempotent. A segment is finished when its frames are renamed from
``<video>.partial`` to ``<video>`` and the manifest says so; a re-run of the same command
skips finished segments, reuses finished simulations, and redoes the rest. The jsons,
``segments.json`` and ``report.json`` are rebuilt from the manifest at the end of every
run (also an interrupted one), so they never name a missing image.
"""

from __future__ import annotations

import errno
import hashlib
import json
import logging
import os
import shutil
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from blanketgen.annotate.coco import CocoKeypointsJson
from blanketgen.annotate.hybrik import HybrikJson, write_json_atomic
from blanketgen.body.base import BodyModel
from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.pw3d import DatasetError, list_sequences
from blanketgen.runner.context import SequenceContext, valid_runs
from blanketgen.runner.executors import make_executor
from blanketgen.runner.manifest import Manifest
from blanketgen.runner.report import build_report
from blanketgen.runner.segment import segment_rng, video_name
from blanketgen.runner.worker import Worker, work_dir
from blanketgen.simulate.segments import next_start

log = logging.getLogger(__name__)

# Config fields that change speed, not output: left out of the config hash.
_NOT_HASHED = {("render", "threads"), ("render", "chunk_frames")}


@dataclass
class StageTimes:
    """Wall seconds per stage, and frames through each, for the run report."""

    seconds: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    frames: dict[str, int] = field(default_factory=lambda: defaultdict(int))

    def add(self, stage: str, seconds: float, frames: int) -> None:
        self.seconds[stage] += seconds
        self.frames[stage] += frames

    def per_frame(self) -> dict[str, float]:
        return {k: self.seconds[k] / max(1, self.frames[k]) for k in self.seconds}


@dataclass
class RunResult:
    out: Path
    segments: list[dict]
    times: StageTimes
    report: dict
    skipped_segments: int = 0  # finished by an earlier run


class RunInterrupted(RuntimeError):
    """SIGINT or a failed task: finished work is kept, the run can be resumed."""


def output_config(cfg: BlanketGenConfig) -> dict:
    """The config fields the output depends on: what segments.json records and the hash covers."""
    data = cfg.model_dump(mode="json")
    for section, key in _NOT_HASHED:
        data.get(section, {}).pop(key, None)
    return data


def config_hash(cfg: BlanketGenConfig) -> str:
    return hashlib.sha256(json.dumps(output_config(cfg), sort_keys=True).encode()).hexdigest()


def task_id(kind: str, split: str, seq: str, subject: int, start: int, chash: str, data: str = "") -> str:
    """Deterministic: the same segment of the same data under the same config has the same
    id in every run. ``data`` fingerprints the sequence file and the run's last frame, so a
    changed input is redone rather than resumed."""
    key = f"{kind}|{split}|{seq}|{subject}|{start}|{chash}|{data}"
    return hashlib.sha256(key.encode()).hexdigest()[:20]


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


@dataclass
class _Chain:
    """One subject's run of usable frames: its segments are simulated one after another."""

    split: str
    seq: str
    pkl: str
    subject: int
    run_start: int
    run_end: int
    index: int = 0  # position in the plan: how results find their chain
    digest: str = ""  # of the sequence file

    def sid(self, start: int, chash: str) -> str:
        return task_id("segment", self.split, self.seq, self.subject, start, chash, f"{self.digest}|{self.run_end}")


@dataclass
class _Pending:
    """A segment whose simulation is done and whose chunks are rendering."""

    sid: str
    chain: _Chain
    start: int
    sim: dict | None  # None while the simulation runs
    chunks_left: set = field(default_factory=set)
    chunk_files: dict = field(default_factory=dict)
    color: list = field(default_factory=list)
    enqueued: int = 0  # frames [0, enqueued) of the segment have a render task


class Augmenter:
    """Plans the tasks, hands them to an executor, records what finished, writes the jsons."""

    def __init__(self, cfg: BlanketGenConfig, body: BodyModel | None = None, simulator=None, renderer=None,
                 workers: int = 1, executor: str = "local", ray_address: str | None = None, render_gpus: float = 0.0,
                 progress=None) -> None:
        self.cfg = cfg
        self.workers, self.executor_kind, self.ray_address, self.render_gpus = workers, executor, ray_address, render_gpus
        if workers > 1 and not cfg.render.threads:  # share the cores between the workers' Cycles
            self.cfg = cfg.with_overrides(**{"render.threads": max(1, (os.cpu_count() or 1) // workers)})
        self.worker = Worker(self.cfg, body, simulator, renderer)
        self.times = StageTimes()
        self.progress = progress  # a runner.progress.RunProgress, or None
        self.chash = config_hash(cfg)

    # -- public -----------------------------------------------------------------------
    def run(self, root: Path, out: Path, splits: tuple[str, ...], sequences: set[str] | None = None) -> RunResult:
        root, out = Path(root), Path(out)
        prepare_output(out, root)
        items = list_sequences(root, splits, sequences)
        if not items:
            raise DatasetError(f"{root}: no sequence files under sequenceFiles/{{{','.join(splits)}}}")
        manifest = Manifest(out / "manifest.sqlite")
        try:
            manifest.check_config(self.chash, self.cfg.model_dump_json())
            manifest.set_meta("pw3d_root", str(root.resolve()))
            chains, stats = self._plan(items, root)
            for c in {(c.split, c.seq, c.digest) for c in chains}:
                if manifest.forget_stale(*c):
                    log.warning("%s/%s changed since the last run: its videos are made anew", c[0], c[1])
            splits = sorted({split for split, _ in items})
            try:
                skipped = self._execute(chains, root, out, manifest)
            except BaseException:
                # Whatever stopped the run, the jsons list exactly the finished videos.
                self._assemble(out, manifest, stats, splits, 0)
                raise
            return self._assemble(out, manifest, stats, splits, skipped)
        finally:
            manifest.close()

    # -- planning -------------------------------------------------------------------------
    def _plan(self, items, root: Path) -> tuple[list[_Chain], list[dict]]:
        chains, stats = [], []
        for split, pkl in items:
            t = time.perf_counter()
            ctx: SequenceContext = self.worker.context({"split": split, "pkl": str(pkl), "root": str(root)})
            self.times.add("body", time.perf_counter() - t, ctx.n * ctx.seq.num_subjects)
            digest = file_digest(Path(pkl))
            for p in range(ctx.seq.num_subjects):
                usable, fast = ctx.tracks[p].usable, ctx.fast[p]
                if fast.any():
                    log.info("%s subject %d: %d frames move faster than the cloth solver can follow; cut there",
                             ctx.seq.name, p, int((fast & usable).sum()))
                if (~usable).any():
                    log.info("%s subject %d: %d frames without a usable camera pose are not generated",
                             ctx.seq.name, p, int((~usable).sum()))
                for a, b in valid_runs(usable & ~fast):
                    chains.append(_Chain(split, ctx.seq.name, str(pkl), p, a, b, len(chains), digest))
                stats.append({"split": split, "sequence": ctx.seq.name, "person_id": p, "frames_in": ctx.n,
                              "no_usable_camera": int((~usable).sum()), "body_too_fast": int((fast & usable).sum())})
        return chains, stats

    # -- execution ------------------------------------------------------------------------
    def _task(self, kind: str, chain: _Chain, start: int, root: Path, out: Path, **extra) -> dict:
        return {"kind": kind, "id": chain.sid(start, self.chash),
                "out": str(out), "root": str(root), "pkl": chain.pkl, "split": chain.split, "subject": chain.subject,
                "start": start, "run_end": chain.run_end, **extra}

    def _execute(self, chains: list[_Chain], root: Path, out: Path, manifest: Manifest) -> int:
        """Runs every unfinished task; returns how many segments an earlier run had finished.

        Rendering streams behind simulation: a simulation task writes its blanket chunk by
        chunk (``work/<id>/blanket_<first frame>.npy``, each once its frames passed quality
        control), and the chunk's render task is handed out while the simulation goes on.
        """
        total = sum(c.run_end - c.run_start for c in chains)
        if self.progress:
            self.progress.start(total)
        (out / "logs").mkdir(exist_ok=True)
        executor = make_executor(self.executor_kind, self.cfg, self.worker, self.workers, self.ray_address, self.render_gpus,
                                 str(out / "logs"))
        if self.progress:
            self.progress.executor(executor.name)
        queue: list[dict] = []  # render tasks first (they free memory), then simulations
        running: dict = {}
        pending: dict[str, _Pending] = {}
        skipped = 0
        stride = self.cfg.cloth.min_segment_stride

        def advance_chain(chain: _Chain, start: int) -> None:
            """Walk a chain from `start`, skipping what is finished, up to the first task to run."""
            nonlocal skipped
            while start < chain.run_end:
                sid = chain.sid(start, self.chash)
                done = manifest.get(sid)
                if done is not None and (not done["frames"] or (out / "imageFiles" / chain.split / chain.seq / done["video"]).exists()):
                    skipped += 1
                    after = min(next_start(start, done["end"], stride), chain.run_end)
                    self._tick(after - start, None)
                    start = after
                    continue
                seg = self._open_segment(chain, start, sid, out, pending)
                sim = manifest.get(sid + ":sim")
                if sim is not None and (work_dir(out, sid) / "blanket.npy").exists():
                    self._simulated(seg, sim, root, out, queue, manifest, pending)
                    start = min(next_start(start, sim["end"], stride), chain.run_end)
                    continue
                queue.append(self._task("simulate", chain, start, root, out, chain_ref=chain.index))
                return

        clean = False
        try:
            for chain in chains:
                advance_chain(chain, chain.run_start)
            while queue or running:
                queue.sort(key=lambda t: t["kind"] != "render")
                while queue and len(running) < executor.capacity:
                    task = queue.pop(0)
                    running[executor.submit(task)] = task
                finished = executor.wait(list(running))
                for seg in pending.values():  # chunks a running simulation has finished
                    if seg.sim is None:
                        self._stream(seg, root, out, queue)
                for handle in finished:
                    task = running.pop(handle)
                    res = self._result(executor, handle, task, chains, out)
                    chain = chains[task["chain_ref"]]
                    if task["kind"] == "simulate":
                        self.times.add("simulate", res["seconds"]["simulate"], res["simulated_frames"])
                        manifest.done(task["id"] + ":sim", "simulate", chain.split, chain.seq, chain.subject, task["start"], res,
                                      chain.digest)
                        self._simulated(pending[task["id"]], res, root, out, queue, manifest, pending)
                        after = min(next_start(task["start"], res["end"], stride), chain.run_end)
                        self._tick(after - res["end"], None)
                        advance_chain(chain, after)
                    else:
                        for stage, sec in res["seconds"].items():
                            self.times.add(stage, sec, res["frames"])
                        self._tick(res["frames"], res["worker"])
                        seg = pending[task["id"]]
                        seg.chunks_left.discard(task["chunk"][0])
                        seg.chunk_files[task["chunk"][0]] = res["chunk_file"]
                        if seg.sim is not None and not seg.chunks_left:
                            self._finish(seg, out, manifest)
                            del pending[task["id"]]
            clean = True
        except KeyboardInterrupt:
            raise RunInterrupted("interrupted") from None
        finally:
            executor.shutdown(wait=clean)
            if not clean:  # half-rendered videos are not kept (a resume would redo them anyway)
                for seg in pending.values():
                    shutil.rmtree(self._partial_dir(out, seg.chain, seg.start), ignore_errors=True)
            if self.progress:
                self.progress.stop()
        return skipped

    def _result(self, executor, handle, task: dict, chains: list[_Chain], out: Path) -> dict:
        try:
            return executor.result(handle)
        except (DatasetError, KeyboardInterrupt):
            raise
        except OSError as err:
            raise _disk_error(err, out) from None
        except Exception as err:  # a worker died or Blender failed: name the task, keep the rest
            log.exception("task %s failed", task)
            what = video_name(chains[task["chain_ref"]].seq, task["subject"], task["start"])
            raise RunInterrupted(f"{task['kind']} task of {what} failed ({type(err).__name__}: {err}); "
                                 f"details in {out / 'logs' / 'blanketgen.log'}") from err

    @staticmethod
    def _partial_dir(out: Path, chain: _Chain, start: int) -> Path:
        return out / "imageFiles" / chain.split / chain.seq / (video_name(chain.seq, chain.subject, start) + ".partial")

    def _open_segment(self, chain: _Chain, start: int, sid: str, out: Path, pending: dict) -> _Pending:
        """A segment about to be made: whatever an interrupted run left of it is discarded."""
        shutil.rmtree(self._partial_dir(out, chain, start), ignore_errors=True)
        wd = work_dir(out, sid)
        for old in wd.glob("chunk_*.json"):
            old.unlink()
        for old in wd.glob("blanket_*.npy"):  # streamed chunks of an unfinished simulation
            old.unlink()
        rng = segment_rng(self.cfg.seed, chain.seq, chain.subject, start, self.chash)
        seg = _Pending(sid, chain, start, None, set(), {}, [float(c) for c in rng.uniform(0.0, 1.0, 3)])
        pending[sid] = seg
        return seg

    def _enqueue(self, seg: _Pending, a: int, b: int, root: Path, out: Path, queue: list) -> None:
        seg.chunks_left.add(a)
        seg.enqueued = b
        queue.append(self._task("render", seg.chain, seg.start, root, out, chunk=[a, b],
                                video_dir=str(self._partial_dir(out, seg.chain, seg.start)), color=seg.color,
                                chain_ref=seg.chain.index))

    def _stream(self, seg: _Pending, root: Path, out: Path, queue: list) -> None:
        size = self.cfg.render.chunk_frames
        while (work_dir(out, seg.sid) / f"blanket_{seg.enqueued:05d}.npy").exists():
            self._enqueue(seg, seg.enqueued, seg.enqueued + size, root, out, queue)

    def _simulated(self, seg: _Pending, sim: dict, root: Path, out: Path, queue: list, manifest: Manifest, pending: dict) -> None:
        """The simulation of seg ended: hand out the chunks not yet streamed."""
        seg.sim = sim
        m = sim["end"] - seg.start
        if m == 0:
            log.warning("%s subject %d: blanket fell off while settling at frame %d", seg.chain.seq, seg.chain.subject, seg.start)
        size = self.cfg.render.chunk_frames
        while seg.enqueued < m:
            self._enqueue(seg, seg.enqueued, min(seg.enqueued + size, m), root, out, queue)
        if not seg.chunks_left:
            self._finish(seg, out, manifest)
            del pending[seg.sid]

    def _finish(self, seg: _Pending, out: Path, manifest: Manifest) -> None:
        chain, start, sim = seg.chain, seg.start, seg.sim
        name = video_name(chain.seq, chain.subject, start)
        video_dir = out / "imageFiles" / chain.split / chain.seq / name
        tmp_dir = video_dir.with_name(name + ".partial")
        m = sim["end"] - start
        if m:
            if video_dir.exists():
                shutil.rmtree(video_dir)
            os.replace(tmp_dir, video_dir)
        after = min(next_start(start, sim["end"], self.cfg.cloth.min_segment_stride), chain.run_end)
        record = {"split": chain.split, "sequence": chain.seq, "person_id": chain.subject, "video": name,
                  "start": start, "end": sim["end"], "frames": m, "reason": sim["reason"],
                  "frames_skipped_after": after - sim["end"],
                  "projected_vertices": sim["projected_vertices"], "max_penetration_mm": sim["max_penetration_mm"],
                  "chunks": [seg.chunk_files[k] for k in sorted(seg.chunk_files)], "task_id": seg.sid}
        manifest.done(seg.sid, "segment", chain.split, chain.seq, chain.subject, start, record, chain.digest)
        if m:
            log.info("%s: frames %d-%d (%s)", name, start, sim["end"] - 1, sim["reason"])

    def _tick(self, frames: int, worker: str | None) -> None:
        if self.progress and frames:
            self.progress.advance(frames, worker)

    # -- outputs --------------------------------------------------------------------------
    def _assemble(self, out: Path, manifest: Manifest, stats: list[dict], splits: list[str], skipped: int) -> RunResult:
        """The jsons, segments.json and report.json from the manifest's finished segments."""
        jsons = {s: HybrikJson() for s in splits}
        cocos = {s: CocoKeypointsJson() for s in splits}
        segments = []
        for seg in manifest.segments():
            js = jsons.setdefault(seg["split"], HybrikJson())
            coco = cocos.setdefault(seg["split"], CocoKeypointsJson())
            n_interp, cov = 0, []
            for chunk in seg.pop("chunks"):
                for rec in json.loads((out / chunk).read_text())["records"]:
                    if rec["coverage"] is not None:
                        cov.append(rec["coverage"])
                    image_id = js.add_record(rec["image"], rec["hybrik"])
                    n_interp += int(rec["image"].get("camera_interpolated", False))
                    first = len(js.annotations) - len(rec["hybrik"])
                    coco.add_image(image_id, f"{rec['image']['sequence']}/{rec['image']['file_name']}", rec["image"]["width"],
                                   rec["image"]["height"], source_sequence=rec["image"]["source_sequence"],
                                   source_frame=rec["image"]["source_frame"], video=rec["image"]["video"])
                    for k, ann in enumerate(rec["coco"]):
                        coco.add_annotation(image_id, {**ann, "hybrik_annotation_id": first + k})
            seg["camera_interpolated"] = n_interp
            seg["coverage"] = {"mean": float(np.mean(cov)), "min": min(cov), "max": max(cov)} if cov else None
            segments.append(seg)
        for split in sorted(jsons):
            jsons[split].write(out / "json" / f"3DPW_{split}.json")
            cocos[split].write(out / "json" / f"coco_keypoints_{split}.json")
        write_json_atomic(out / "segments.json", {"segments": segments, "pw3d_root": manifest.get_meta("pw3d_root"),
                                                  "config": output_config(self.cfg), "config_hash": self.chash})
        report = build_report(stats, segments)
        write_json_atomic(out / "report.json", report)
        (out / "logs").mkdir(exist_ok=True)
        write_json_atomic(out / "logs" / "timing.json", {"stage_seconds_per_frame": self.times.per_frame(),
                                                         "stage_seconds": dict(self.times.seconds)})
        return RunResult(out, segments, self.times, report, skipped)


def _disk_error(err: OSError, out: Path) -> Exception:
    if err.errno == errno.ENOSPC:
        return RunInterrupted(f"disk full writing under {out} ({err.filename or err}); finished videos are kept: "
                              "free some space and re-run the same command to resume")
    return RunInterrupted(f"cannot write under {out}: {err}; finished videos are kept, re-run the same command to resume")


_MARKER = ".blanketgen"


def prepare_output(out: Path, root: Path) -> None:
    """Refuse to write into a folder that is not ours (or into the input)."""
    out = out.resolve()
    if out == root.resolve():
        raise DatasetError(f"--out {out} would write inside the input root {root}")
    if out.exists() and any(out.iterdir()) and not (out / _MARKER).exists():
        raise DatasetError(f"--out {out} exists, is not empty and was not made by BlanketGen; choose another folder")
    out.mkdir(parents=True, exist_ok=True)
    (out / _MARKER).write_text("BlanketGen output folder\n")
