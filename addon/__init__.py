"""photonbake for Blender: photon-mapped lightmaps and caustic maps.

Logic that needs no bpy lives in `params`, `naming`, `convert`, `node_values` and `node_walk`; the bpy side is
`properties` (scene.photonbake, obj.photonbake), `extract` (depsgraph → photonbake.Scene),
`operators` (the bake), `apply` (files → images, UV layers), `preview` (the "Show baked lighting"
toggle), `export` (the baked glTF export) and `panels`.
"""
import bpy

from . import export, operators, panels, properties

classes = (
    *properties.classes,
    *operators.classes,
    *export.classes,
    *panels.classes,
)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    properties.register()
    operators.register()
    export.register()


def unregister():
    export.unregister()
    operators.unregister()
    properties.unregister()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
