"""Small builders for a Blender scene from numpy arrays."""

from __future__ import annotations

import contextlib

import bpy
import numpy as np

from blanketgen.silence import fd_silenced


def quiet_stdout() -> contextlib.AbstractContextManager[None]:
    """Blender's C code prints a line per saved frame; keep it off the user's terminal."""
    return fd_silenced(1)


def reset() -> bpy.types.Scene:
    """An empty scene: nothing from an earlier segment leaks into the next."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def mesh_object(name: str, vertices: np.ndarray, faces: np.ndarray) -> bpy.types.Object:
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(np.asarray(vertices, dtype=np.float64).tolist(), [], np.asarray(faces).tolist())
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def set_vertices(obj: bpy.types.Object, vertices: np.ndarray) -> None:
    mesh = obj.data
    mesh.vertices.foreach_set("co", np.ascontiguousarray(vertices, dtype=np.float32).ravel())
    mesh.update()


def evaluated_vertices(obj: bpy.types.Object) -> np.ndarray:
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    mesh = ev.to_mesh()
    out = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", out)
    ev.to_mesh_clear()
    return out.reshape(-1, 3) @ np.asarray(obj.matrix_world)[:3, :3].T + np.asarray(obj.matrix_world)[:3, 3]


def collider(obj: bpy.types.Object, thickness: float, friction: float) -> None:
    obj.modifiers.new("Collision", "COLLISION")
    obj.collision.thickness_outer = thickness
    obj.collision.thickness_inner = 0.0
    obj.collision.cloth_friction = friction
    obj.collision.damping = 0.1
