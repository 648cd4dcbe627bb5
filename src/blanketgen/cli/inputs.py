"""What ``augment`` reads, from its options: a 3DPW root, sequence files or a Fit3D root's
recordings (a usage error, one line and exit 2, for options that do not go together)."""

from __future__ import annotations

import os
from pathlib import Path

from blanketgen.cli.common import fail


def comma_list(value: str | None) -> list[str] | None:
    """A comma-separated option as its items (None: not given)."""
    return [v.strip() for v in value.split(",") if v.strip()] if value else None


Fit3dSelection = tuple[Path | None, list[str] | None, list[str] | None, list[str] | None]


def select_input(
    dataset: str,
    pw3d_root: Path | None,
    sequences_dir: Path | None,
    inputs: list[Path],
    splits: tuple[str, ...] | None,
    names: set[str] | None,
    fit3d: Fit3dSelection = (None, None, None, None),
) -> tuple[Path, list[tuple[str, Path]] | None]:
    """The input folder recorded in the output, and the sequence files (None: the 3DPW root's;
    a Fit3D recording is named by its camera json)."""
    from blanketgen.datasets.sequence_file import list_sequence_files

    data_root, subjects, actions, cameras = fit3d
    if dataset != "fit3d" and (data_root is not None or subjects or actions or cameras):
        fail(f"--root, --subjects, --actions and --cameras are for --dataset fit3d, not {dataset}")
    if dataset == "pw3d":
        if pw3d_root is None or sequences_dir is not None or inputs:
            fail("--dataset pw3d reads --pw3d-root ROOT (--sequences-dir and --input are for --dataset sequence)")
        return pw3d_root, None
    if dataset == "fit3d":
        if data_root is None or pw3d_root is not None or sequences_dir is not None or inputs:
            fail("--dataset fit3d reads --root ROOT (the folder holding <subset>/<subject>/)")
        return data_root, _fit3d_items(data_root, subjects, actions, cameras, splits, names)
    if dataset != "sequence":
        fail(f"--dataset {dataset!r}: allowed pw3d, fit3d, sequence")
    if pw3d_root is not None or (sequences_dir is None) == (not inputs):
        fail("--dataset sequence reads either --sequences-dir DIR or --input FILE (repeated), not --pw3d-root")
    sources = [sequences_dir] if sequences_dir is not None else inputs
    items = list_sequence_files(sources, splits, names)
    root = (
        sequences_dir
        if sequences_dir is not None
        else Path(os.path.commonpath([p.absolute().parent for _, p in items]))
    )
    return root, items


def _fit3d_items(
    root: Path,
    subjects: list[str] | None,
    actions: list[str] | None,
    cameras: list[str] | None,
    splits: tuple[str, ...] | None,
    names: set[str] | None,
) -> list[tuple[str, Path]]:
    """(subset, input) per chosen subject-action: its cameras as one scene (a group_path,
    simulated once), or one camera's json when only one is chosen; none is a usage error
    naming the filter."""
    from blanketgen.datasets.fit3d import fit3d_paths, group_path, list_fit3d

    groups: dict[tuple[str, str, str], list[str]] = {}
    for subset, subject, action, camera in list_fit3d(root, subjects, actions, cameras):
        if (splits is None or subset in splits) and (names is None or f"{subject}_{action}_{camera}" in names):
            groups.setdefault((subset, subject, action), []).append(camera)
    found = [
        (subset, fit3d_paths(root, subset, subject, action, cams[0])["camera"])
        if len(cams) == 1
        else (subset, group_path(root, subset, subject, action, cams))
        for (subset, subject, action), cams in groups.items()
    ]
    if not found:
        chosen = ", ".join(
            f"{flag} {','.join(v)}"
            for flag, v in (("--subjects", subjects), ("--actions", actions), ("--cameras", cameras))
            if v
        )
        fail(
            f"{root}: no Fit3D recording (<subset>/<subject>/camera_parameters/<camera>/<action>.json)"
            + (f" matches {chosen}" if chosen else "")
        )
    return found
