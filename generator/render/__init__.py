"""The Blender renderer adapter: the only place in the project that imports ``bpy``.

It reads a sequence spec and draws it; it decides nothing. Conversions between the project's
conventions (docs/conventions.md) and Blender's happen here and nowhere else.
"""
