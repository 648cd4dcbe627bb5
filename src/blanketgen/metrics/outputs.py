"""What ``evaluate`` writes: metrics.json, metrics.csv and two plots."""

from __future__ import annotations

import csv
from pathlib import Path


def flat_rows(result: dict) -> list[dict]:
    rows = [{"group": "all", "subset": "all", **result["all"]}]
    for group in ("visibility", "coverage", "sequence", "per_joint"):
        rows += [{"group": group, "subset": k, **v} for k, v in result[group].items()]
    return rows


def write_outputs(result: dict, out: Path) -> list[Path]:
    from blanketgen.atomic import atomic_file, write_json_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "metrics.json", result)
    rows = flat_rows(result)
    cols = ["group", "subset"] + sorted({k for r in rows for k in r} - {"group", "subset"})
    with atomic_file(out / "metrics.csv") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return [out / "metrics.json", out / "metrics.csv", *_plots(result, out)]


def _plots(result: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = "mpjpe_mm" if result["kind"] == "3d" else "nme"
    bins = [(k, v) for k, v in result["coverage"].items() if v.get(key) is not None]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.bar([k for k, _ in bins], [v[key] for _, v in bins], color="#3b7dd8", label=key.replace("_", " "))
    if result["kind"] == "3d":
        ax.plot([k for k, _ in bins], [v["pa_mpjpe_mm"] for _, v in bins], "o-", color="#d8573b", label="PA-MPJPE")
    for i, (_, v) in enumerate(bins):
        ax.annotate(f"n={v['people']}", (i, v[key]), ha="center", va="bottom", fontsize=8)
    ax.set_xlabel("blanket coverage of the person's silhouette")
    ax.set_ylabel("mm" if result["kind"] == "3d" else "error / bbox size")
    ax.set_title("error by blanket coverage")
    ax.legend()
    fig.tight_layout()
    p1 = out / "error_by_coverage.png"
    fig.savefig(p1, dpi=120)
    plt.close(fig)

    curve = result.get("pck_curve_mm") or result["pck_curve_bbox"]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(curve["thresholds"], curve["pck"], "-", color="#3b7dd8")
    ax.set_xlabel("threshold (mm)" if result["kind"] == "3d" else "threshold (fraction of bbox size)")
    ax.set_ylabel("PCK")
    ax.set_ylim(0, 1)
    ax.set_title("PCK curve")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    p2 = out / "pck_curve.png"
    fig.savefig(p2, dpi=120)
    plt.close(fig)
    return [p1, p2]
