"""``blanketgen synth``: BlanketSet in silico (synth.run)."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from blanketgen.cli.common import BACKEND_HELP, Preset, app, backend_overrides, console, fail, parse_size, setup_logging


@app.command()
def synth(
    out: Path = typer.Option(..., "--out", help="output folder: source/ (the twin), augmented/, recordings.json"),
    plan: Path | None = typer.Option(None, "--plan", help="a recording plan CSV (blanketgen protocol plan)"),
    movements: str = typer.Option("all", "--movements", help="all, or numbers / names: 1,2 or 'knee bend'"),
    subjects: int = typer.Option(1, "--subjects", min=1, max=10000, help="participants (one per bed)"),
    bip: str = typer.Option("off,full,half", "--bip", help="blanket initial positions: off, full, half"),
    blankets: str = typer.Option(
        "white_light",
        "--blankets",
        help="comma-separated presets: black_heavy, white_light, green_heavy, grey_heavy, orange_heavy",
    ),
    bpm: str = typer.Option("30-120", "--bpm", help="timing range, beats per minute (0.5-2 s per timing)"),
    timings: int = typer.Option(
        20, "--timings", min=1, max=1000, help="position changes per recording (the protocol's 20)"
    ),
    size: str | None = typer.Option(None, "--size", help="WxH of the colour frames (default the Kinect's 1920x1080)"),
    config: Path | None = typer.Option(
        None, "--config", help="YAML config (see README); the preset's values go over it"
    ),
    backend: Preset | None = typer.Option(None, "--backend", help=BACKEND_HELP + " (default: the config's, fast)"),
    seed: int | None = typer.Option(
        None, "--seed", min=0, help="seed of participants, motion variation and timings (0)"
    ),
    workers: int = typer.Option(1, "--workers", min=1, max=64, help="parallel worker processes"),
    preset: str | None = typer.Option(None, "--preset", help="demo: 8 movements x 3 BIPs, few timings, small frames"),
    quiet: bool = typer.Option(False, "--quiet"),
) -> None:
    """Fully synthetic in-bed recordings: the 8 BlanketSet movements under simulated blankets, with a twin without."""
    from blanketgen.config import ConfigError, load_config
    from blanketgen.datasets.pw3d import DatasetError
    from blanketgen.extras import MissingExtra
    from blanketgen.runner.progress import RunProgress
    from blanketgen.runner.worker import one_torch_thread
    from blanketgen.synth import recordings as plans
    from blanketgen.synth.blankets import PRESETS
    from blanketgen.synth.run import DEMO, run_synth
    from blanketgen.synth.subjects import sample_participants

    if preset not in (None, "demo"):
        fail(f"--preset {preset}: allowed demo")
    overrides: dict = {**backend_overrides(backend), "seed": seed}
    wh = parse_size(size) or (DEMO.size if preset == "demo" else None)
    try:
        span = plans.parse_bpm(bpm) if preset != "demo" or bpm != "30-120" else DEMO.bpm
        n_timings = DEMO.timings if preset == "demo" and timings == 20 else timings
        if preset == "demo":
            overrides.update(DEMO.overrides)
        cfg = load_config(config).with_overrides(**overrides)
        if cfg.cover != "each":
            raise ConfigError("cover: all is not for synth (one person per bed); leave cover at each")
        seed = cfg.seed
        if plan is not None:
            recs = plans.from_plan(plan, seed, n_timings)
        else:
            moves = plans.parse_movements(movements)
            bips = [b.strip() for b in bip.split(",") if b.strip()]
            names = [b.strip() for b in blankets.split(",") if b.strip()]
            if preset == "demo":
                # A different blanket per movement, all five shown; the same participants
                # throughout. Blanket and seed follow the movement's number, so a subset
                # (--movements 6) makes the same recordings as the whole demo does.
                people = sample_participants(subjects, seed)
                recs = [
                    r
                    for m in moves
                    for r in plans.balanced(
                        subjects,
                        [m],
                        bips,
                        [list(PRESETS)[(m - 1) % len(PRESETS)]],
                        span,
                        seed + 100 * (m - 1),
                        n_timings,
                        people,
                    )
                ]
            else:
                recs = plans.balanced(subjects, moves, bips, names, span, seed, n_timings)
    except (ConfigError, ValueError) as err:
        fail(str(err))
    from blanketgen.synth.kinect import COLOR_SIZE

    out.mkdir(parents=True, exist_ok=True)
    setup_logging(out, quiet)
    t = time.perf_counter()
    one_torch_thread()  # the driver poses bodies too
    try:
        res = run_synth(out, recs, cfg, wh or COLOR_SIZE, workers, None if quiet else RunProgress(console))
    except (MissingExtra, DatasetError, ConfigError, ValueError) as err:
        fail(str(err))
    wall = time.perf_counter() - t
    console.print(
        f"{len(recs)} recordings, {res.frames} blanketed frames in {wall:.0f} s: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in res.seconds.items())
    )
    for short in res.short:
        console.print(f"[yellow]kept short[/yellow] {short.line()}")
    typer.echo(f"twin (no blanket):   {(out / 'source').resolve()}")
    typer.echo(f"augmented:           {(out / 'augmented').resolve()}")
    for p in res.files:
        typer.echo(f"wrote                {p.resolve()}")
