"""The only package that imports Blender (``bpy``).

Everything here turns plain arrays into a Blender scene and back. Nothing outside this
package sees a Blender type; import it lazily (``from blanketgen.blender import ...``)
so that the rest of BlanketGen works without Blender installed.
"""

try:
    import bpy  # noqa: F401
except ImportError as err:  # pragma: no cover - depends on the environment
    raise ImportError(
        "BlanketGen's Blender backend needs the 'bpy' module (pip install bpy==5.0.1, Python 3.11)"
    ) from err
