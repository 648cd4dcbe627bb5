"""The import graph of blanketgen, read from the source with ast: no package imports one
above it, and the packages import each other without a cycle."""

from __future__ import annotations

import ast
import graphlib
from pathlib import Path

import blanketgen

SRC = Path(blanketgen.__file__).parent


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, ast.Module]:
    return {_module_name(p): ast.parse(p.read_text(), str(p)) for p in sorted(SRC.rglob("*.py"))}


MODULES = _modules()


def _target(name: str) -> str:
    """The module an imported dotted name lives in (``blanketgen.mesh.grid.grid`` -> ``blanketgen.mesh.grid``)."""
    while name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def module_edges() -> set[tuple[str, str]]:
    """(importer, imported) for every import of a blanketgen module, those inside functions too."""
    edges = set()
    for mod, tree in MODULES.items():
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [f"{node.module}.{a.name}" for a in node.names]
            else:
                continue
            edges |= {(mod, _target(n)) for n in names if n.startswith("blanketgen.")}
    return edges


def package(module: str) -> str:
    """``blanketgen.runner.scene`` -> ``runner``; a top-level module is its own package."""
    return module.split(".")[1] if "." in module else module


def package_graph(drop: set[tuple[str, str]] = frozenset()) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for a, b in module_edges():
        pa, pb = package(a), package(b)
        if pa != pb and (pa, pb) not in drop and pa != "blanketgen":
            graph.setdefault(pa, set()).add(pb)
    return graph


def cycle(graph: dict[str, set[str]]) -> list[str] | None:
    try:
        graphlib.TopologicalSorter(graph).prepare()
    except graphlib.CycleError as err:
        return list(err.args[1])
    return None


def test_the_graph_reader_sees_imports_at_module_level_and_in_functions():
    edges = module_edges()
    assert ("blanketgen.runner.context", "blanketgen.datasets.pw3d") in edges
    assert ("blanketgen.synth.run", "blanketgen.runner.augment") in edges  # imported inside run_synth
    assert cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) is not None and cycle({"a": {"b"}, "b": {"c"}}) is None


def test_synth_depth_reaches_the_runner_only_through_its_public_replay():
    into_runner = {b for a, b in module_edges() if a == "blanketgen.synth.depth" and package(b) == "runner"}
    assert into_runner == {"blanketgen.runner.replay"}


def test_the_cloth_backend_imports_no_renderer():
    assert not {
        (a, b) for a, b in module_edges() if package(a) == "newton" and package(b) in ("render", "raster", "blender")
    }


def test_mesh_geometry_is_one_package_of_numpy_and_scipy_that_imports_only_the_camera():
    mesh = {m: t for m, t in MODULES.items() if package(m) == "mesh"}
    assert {
        "blanketgen.mesh.inside",
        "blanketgen.mesh.closest",
        "blanketgen.mesh.grid",
        "blanketgen.mesh.subdivision",
        "blanketgen.mesh.rays",
        "blanketgen.mesh.normals",
        "blanketgen.mesh.surface",
        "blanketgen.mesh.raster",
    } <= set(mesh)
    for mod, tree in mesh.items():
        for node in ast.walk(tree):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            for n in names:
                assert n.split(".")[0] in ("__future__", "numpy", "scipy", "math") or package(_target(n)) in (
                    "mesh",
                    "camera",
                ), (mod, n)
    # The geometry is defined there and nowhere else.
    defined = {(m, f.name) for m, t in MODULES.items() for f in ast.walk(t) if isinstance(f, ast.FunctionDef)}
    for name in (
        "winding_number",
        "inside",
        "distance_to_mesh",
        "closest_points",
        "signed_distance",
        "grid",
        "quads_to_triangles",
        "subdivide_grid",
        "grid_triangles",
        "ray_hits",
        "first_hit",
        "vertex_normals",
        "chamfer_m",
    ):
        assert {package(m) for m, f in defined if f == name} == {"mesh"}, name


def test_the_sequence_record_needs_nothing_above_the_datasets_layer():
    below = {"config", "mesh", "datasets", "atomic", "extras"}
    reached, todo = set(), ["blanketgen.datasets.sequence", "blanketgen.datasets.pw3d"]
    edges = module_edges()
    while todo:
        mod = todo.pop()
        reached.add(mod)
        todo += [b for a, b in edges if a == mod and b not in reached and package(b) in ("datasets", "mesh")]
    assert {package(b) for a, b in edges if a in reached} <= below


def test_no_package_cycle():
    assert cycle(package_graph()) is None


# The pipeline's layers, low to high (docs/architecture.md): a package may import its own layer's
# and lower ones, never a higher one. The engine packages sit above the interfaces they implement.
LAYERS = (
    {"camera", "lens", "video", "atomic", "device", "silence", "extras", "mesh", "plugins"},
    {"config"},
    {"datasets", "body"},
    {"scene"},
    {"simulate", "render"},
    {"blender", "newton", "raster"},
    {"composite", "annotate"},
    {"metrics", "preview"},
    {"hpe"},
    {"browse", "study"},
    {"runner", "labelling"},
    {"synth"},
    {"cli", "config_reference", "testing"},
)


def test_every_package_imports_only_its_layer_and_below():
    level = {name: k for k, layer in enumerate(LAYERS) for name in layer}
    graph = package_graph()
    packages = set(graph) | {b for deps in graph.values() for b in deps}
    assert packages <= set(level), f"packages without a layer: {sorted(packages - set(level))}"
    upward = sorted((a, b) for a, deps in graph.items() for b in deps if level[b] > level[a])
    assert upward == [], f"imports that run up the layers: {upward}"


def test_the_config_imports_no_backend_registry_and_quality_control_no_annotation():
    edges = {(package(a), package(b)) for a, b in module_edges()}
    assert not {("config", "render"), ("config", "simulate"), ("simulate", "annotate")} & edges
