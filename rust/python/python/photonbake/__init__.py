"""photonbake: photon-mapped lightmaps and caustic maps.

    import photonbake
    s = photonbake.Scene()
    m = s.add_material(base_color=(0.8, 0.8, 0.8))
    s.add_mesh("Floor", positions, indices, lightmap_uv=uv, material_indices=mat)
    s.add_point_light((0, 0, 1), 100.0)
    r = photonbake.bake(s, preset="production")
    r.lightmaps["Floor"]          # (H, W, 3) float32, row 0 = top, texel = E/π

Positions are world space in metres; UVs (uv, lightmap_uv and the generated lightmap_uvs) use
Blender's convention (v = 0 at the bottom); images have row 0 at the top. Invalid input raises
ValueError naming the object; a progress callback returning False raises Cancelled.
"""
from ._native import (BakeResult, Cancelled, Scene, __version__, bake, fold_warnings, gltf_add_lightmaps, parameters,
                      preset_settings, presets, read_exr, safe_names, write_exr)

__all__ = ["BakeResult", "Cancelled", "Scene", "bake", "fold_warnings", "gltf_add_lightmaps", "parameters", "preset_settings", "presets",
           "read_exr", "safe_names", "write_exr", "__version__"]
