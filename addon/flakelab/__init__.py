"""Flakelab for Blender: registration only (see properties, operators, panels, material)."""

import bpy

from . import batch, material, operators, panels, preview, properties

_modules = (properties, operators, panels, preview)


@bpy.app.handlers.persistent
def _pack_tables(*_args):
    material.pack_tables()


_cli = None


def register():
    global _cli
    for m in _modules:
        m.register()
    bpy.app.handlers.save_pre.append(_pack_tables)
    # `blender --background --command flakelab ...` (batch.py)
    _cli = bpy.utils.register_cli_command("flakelab", batch.main)


def unregister():
    global _cli
    if _cli is not None:
        bpy.utils.unregister_cli_command(_cli)
        _cli = None
    if _pack_tables in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.remove(_pack_tables)
    for m in reversed(_modules):
        m.unregister()
