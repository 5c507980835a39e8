"""Flakelab for Blender: registration only (see properties, operators, panels, material)."""

import bpy

from . import material, operators, panels, properties

_modules = (properties, operators, panels)


@bpy.app.handlers.persistent
def _pack_tables(*_args):
    material.pack_tables()


def register():
    for m in _modules:
        m.register()
    bpy.app.handlers.save_pre.append(_pack_tables)


def unregister():
    if _pack_tables in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.remove(_pack_tables)
    for m in reversed(_modules):
        m.unregister()
