"""Rich tables for the terminal: the run report and the evaluation metrics."""

from __future__ import annotations

from rich.table import Table


def report_table(report: dict) -> Table:
    """Per sequence, then totals beside the dissertation's."""
    t = Table(title="BlanketGen run report (subject-frames)")
    for col in ("split", "sequence", "in", "written", "kept", "videos", "dropped (reason: frames)", "coverage"):
        t.add_column(col, justify="right" if col in ("in", "written", "kept", "videos", "coverage") else "left")

    def row(split: str, name: str, s: dict) -> None:
        cov = "-" if s["coverage_mean"] is None else f"{100 * s['coverage_mean']:.0f} %"
        drop = ", ".join(f"{k}: {v}" for k, v in s["dropped"].items()) or "-"
        t.add_row(
            split,
            name,
            str(s["frames_in"]),
            str(s["frames_written"]),
            f"{100 * s['kept_ratio']:.1f} %",
            str(s["videos"]),
            drop,
            cov,
        )

    for split, data in report["splits"].items():
        for name, s in data["sequences"].items():
            row(split, name, s)
        row(split, "[b]all[/b]", data["totals"])
    row("", "[b]run[/b]", report["totals"])
    diss = report["dissertation"]
    t.add_row(
        "",
        "dissertation 4.7",
        str(diss["frames_generated"]),
        str(diss["frames_kept"]),
        f"{100 * diss['kept_ratio']:.1f} %",
        str(diss["videos"]),
        f"failed sims: {diss['excluded_failed_simulation']}, frozen camera: {diss['excluded_invalid_camera']}",
        "-",
    )
    return t


def metrics_table(result: dict) -> Table:
    from blanketgen.metrics.outputs import flat_rows

    is3d = result["kind"] == "3d"
    cols = ["mpjpe_mm", "pa_mpjpe_mm", "pck@150mm", "auc"] if is3d else ["pck@0.05", "pck@0.1", "nme"]
    table = Table(
        title=f"{result['people']} people, {'3D' if is3d else '2D'} ({len(result['joints'])} joints)"
        + (f", {result['missing']} without prediction" if result["missing"] else "")
    )
    for c in ["group", "subset", "people", "joints", *cols]:
        table.add_column(c, justify="left" if c in ("group", "subset") else "right")
    for r in flat_rows(result):
        if r["group"] == "per_joint":
            continue
        vals = ["-" if r.get(c) is None else f"{r[c]:.1f}" if c.endswith("_mm") else f"{r[c]:.3f}" for c in cols]
        table.add_row(r["group"], r["subset"], str(r.get("people", "")), str(r.get("joints", 0)), *vals)
    return table


def baseline_table(summary: dict, per_joint: bool = False) -> Table:
    """``blanketgen baseline``: original vs augmented, by visibility and coverage (or per joint)."""
    from blanketgen.hpe.baseline import table_rows

    miss = summary["miss_rate"]
    t = Table(
        title=f"{summary['model']} on {summary['split']}, original vs BlanketGen frames"
        + (" (per joint)" if per_joint else ""),
        caption=f"{summary['people']} people; not found: {100 * miss['original']:.1f} % of originals, "
        f"{100 * miss['augmented']:.1f} % of augmented; {summary['seconds']:.0f} s "
        f"({summary['seconds_per_inference']:.2f} s per crop)",
    )
    metrics = ("pck@0.05", "pck@0.1", "nme")
    for c in ("group", "subset", "joints", *(f"{m}\n{v[:4]}." for m in metrics for v in ("original", "augmented"))):
        t.add_column(c, justify="left" if c in ("group", "subset") else "right")
    for r in table_rows(summary["results"]):
        if (r["group"] == "per_joint") != per_joint:
            continue
        vals = [
            "-" if r[f"{v} {m}"] is None else f"{r[f'{v} {m}']:.3f}" for m in metrics for v in ("original", "augmented")
        ]
        t.add_row(r["group"], r["subset"], str(r["joints"]), *vals)
    return t


SLP_METRICS = ("pckh@0.5", "pck@0.05", "pck@0.1", "nme")


def _cell(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def slp_table(table: dict, per_joint: bool = False) -> Table:
    """``baseline``/``evaluate --dataset slp``: per cover condition, or PCKh@0.5 per joint."""
    rows = [*table["conditions"].items(), ("all", table["all"])]
    who = table.get("model", "predictions")
    t = Table(
        title=f"{who} on SLP ({len(table['subjects'])} subjects)" + (", PCKh@0.5 per joint" if per_joint else ""),
        caption="PCKh: head top to thorax; PCK and NME: the joints' box, side max(w, h); missed: no prediction",
    )
    if per_joint:
        t.add_column("joint")
        for name, _ in rows:
            t.add_column(name, justify="right")
        for joint in table["all"]["per_joint"]:
            t.add_row(joint, *(_cell(g["per_joint"][joint]["pckh@0.5"]) for _, g in rows))
        return t
    for c in ("condition", "images", "missed", *SLP_METRICS):
        t.add_column(c, justify="left" if c == "condition" else "right")
    for name, g in rows:
        t.add_row(name, str(g["images"]), str(g["missed"]), *(_cell(g[m]) for m in SLP_METRICS))
    return t
