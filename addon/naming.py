"""Names the add-on gives to files, images, UV layers and preview materials. No bpy here.

File names are the CLI's (`<name>.lightmap.exr`, `<name>.caustics.exr`, `<name>` made safe by
`photonbake.safe_names`), so a folder written by the add-on, by `scripts/blender_bake.py` and by
`photonbake bake` look alike and `compare.py` reads any of them.
"""

LIGHTMAP_DIR = "//lightmaps"
DEFAULT_UV_LAYER = "Lightmap"
LIGHTMAP = "lightmap"
CAUSTICS = "caustics"
KINDS = (LIGHTMAP, CAUSTICS)
PREVIEW_SUFFIX = ".pbpreview"
#: ID property on images and materials the add-on created, so it only ever replaces or removes
#: its own data-blocks.
TAG = "photonbake"


def id_name_limit(blender_version) -> int:
    """Bytes an ID name may hold: 63 up to Blender 4.5, 255 from 5.0 on."""
    return 255 if tuple(blender_version) >= (5, 0, 0) else 63


def fit(base: str, suffix: str, limit: int) -> str:
    """`base + suffix`, with `base` cut (at a UTF-8 character boundary) so the result fits in
    `limit` bytes. Blender would cut the name itself, after which a look-up by the full name
    finds nothing and a second bake would make `.001` copies."""
    room = limit - len(suffix.encode("utf-8"))
    raw = base.encode("utf-8")
    if len(raw) > room:
        base = raw[:max(room, 0)].decode("utf-8", errors="ignore")
    return base + suffix


def image_name(object_name: str, kind: str, limit: int = 63) -> str:
    """`<object>_lightmap` or `<object>_caustics`."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    return fit(object_name, "_" + kind, limit)


def file_name(stem: str, kind: str) -> str:
    """`<stem>.lightmap.exr` or `<stem>.caustics.exr` (the CLI's names)."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    return f"{stem}.{kind}.exr"


def file_stems(names, safe_names=None) -> dict:
    """`{name: stem}` for object names, in sorted order so that collisions always resolve the same
    way (`-2`, `-3`…). `safe_names` defaults to `photonbake.safe_names`."""
    if safe_names is None:
        import photonbake
        safe_names = photonbake.safe_names
    ordered = sorted(names)
    return dict(zip(ordered, safe_names(ordered)))


def preview_material_name(material_name: str, object_name: str, limit: int = 63) -> str:
    """`<material>.<object>.pbpreview`, cut to fit when long."""
    suffix = "." + object_name + PREVIEW_SUFFIX
    if len(suffix.encode("utf-8")) > limit // 2:
        suffix = "." + fit(object_name, "", limit // 2 - len(PREVIEW_SUFFIX) - 1) + PREVIEW_SUFFIX
    return fit(material_name, suffix, limit)


def is_preview_name(name: str) -> bool:
    return name.endswith(PREVIEW_SUFFIX)
