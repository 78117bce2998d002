"""Headless baking of a .blend with the photonbake add-on.

Inside Blender:
    blender --background scene.blend --python scripts/blender_bake.py -- \
        --preset production --out DIR [--resolution N] [--set key=value]... [--threads N]
With the bpy module:
    python scripts/blender_bake.py scene.blend --preset production --out DIR [...]

Writes `<name>.lightmap.exr` / `<name>.caustics.exr` (the CLI's names) and `report.json` into
DIR; the .blend is neither changed nor saved. The installed extension is used when it is
enabled, else the add-on package is imported from this checkout's addon/ folder. Without
--preset the scene's own photonbake settings are used (PRODUCTION when it has none).
Exit status: 0 on success, 1 on a bake error, 2 on bad arguments.
"""
import argparse
import importlib
import importlib.util
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON_DIR = os.path.join(ROOT, "addon")
PRESETS = ("draft", "preview", "production", "ultra", "custom")


def in_blender() -> bool:
    """True when this script runs inside Blender (`--python`): bpy is loaded before the script
    starts. With the bpy module, the script imports bpy itself."""
    return "bpy" in sys.modules


def parse(argv, blend_required: bool):
    ap = argparse.ArgumentParser(prog="blender_bake.py", description="Bake photon lightmaps of a .blend headlessly.")
    if blend_required:
        ap.add_argument("blend", help="the .blend to bake")
    ap.add_argument("--preset", type=str.lower, choices=PRESETS, help="quality preset (default: the scene's)")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--resolution", type=int, help="lightmap resolution of every object (default: each object's)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override an engine parameter")
    ap.add_argument("--threads", type=int, help="worker threads (default: all cores)")
    ap.add_argument("--gltf", metavar="OUT.glb", help="also export the baked scene as a .glb with MOZ_lightmap "
                    "(the add-on's Export Baked glTF; the .blend on disk is still not changed)")
    return ap.parse_args(argv)


def load_addon():
    """The add-on package: the enabled extension, or addon/ of this checkout (registered here)."""
    import addon_utils
    import bpy
    for name in bpy.context.preferences.addons.keys():
        if name.split(".")[-1] == "photonbake" and name.startswith("bl_ext."):
            return importlib.import_module(name)
    for mod in addon_utils.modules(refresh=False):
        if mod.__name__.split(".")[-1] == "photonbake" and mod.__name__.startswith("bl_ext."):
            addon_utils.enable(mod.__name__, default_set=False)
            return importlib.import_module(mod.__name__)
    name = "photonbake_addon"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, os.path.join(ADDON_DIR, "__init__.py"),
                                                  submodule_search_locations=[ADDON_DIR])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    module.register()
    return module


def run(args) -> int:
    import bpy
    addon = load_addon()
    where = "the installed extension" if addon.__name__.startswith("bl_ext.") else "the add-on of this checkout"
    print(f"blender_bake: using {where} ({addon.__name__})")
    operators = importlib.import_module(addon.__name__ + ".operators")
    params = importlib.import_module(addon.__name__ + ".params")
    import photonbake
    try:
        overrides = params.parse_set(args.set)
    except ValueError as e:
        print(f"blender_bake: {e}", file=sys.stderr)
        return 2
    if args.resolution is not None and args.resolution < 1:
        print("blender_bake: --resolution must be at least 1", file=sys.stderr)
        return 2
    out = os.path.abspath(args.out)
    try:
        info = operators.bake_scene(bpy.context, progress=operators.console_progress(),
                                    preset=args.preset.upper() if args.preset else None, overrides=overrides,
                                    resolution=args.resolution, out_dir=out, apply=bool(args.gltf),
                                    threads=args.threads)
    except photonbake.Cancelled:
        print("blender_bake: cancelled", file=sys.stderr)
        return 1
    except (ValueError, OSError, RuntimeError, MemoryError) as e:
        print(f"blender_bake: {e}", file=sys.stderr)
        return 1
    report = dict(info.report)
    objects = report.setdefault("objects", {})
    def file_names(files):
        return {"file": os.path.basename(files["lightmap"]),
                "caustics_file": os.path.basename(files["caustics"]) if files["caustics"] else None}

    for name, files in info.files.items():
        objects.setdefault(name, {}).update(file_names(files))
    # An atlas page's files are those of the objects on it.
    for page in report.get("atlas", {}).get("pages", []):
        files = next((info.files[o] for o in page["objects"] if o in info.files), None)
        if files:
            page.update(file_names(files))
    report["warnings"] = info.warnings
    report["blend"] = bpy.data.filepath
    report["preset"] = info.preset
    with open(os.path.join(out, "report.json.tmp"), "w") as f:
        json.dump(report, f, indent=1)
    os.replace(os.path.join(out, "report.json.tmp"), os.path.join(out, "report.json"))
    for w in info.warnings:
        print(f"blender_bake: warning: {w}", file=sys.stderr)
    print(f"blender_bake: {operators.summary(info)} -> {out}")
    if args.gltf:
        export = importlib.import_module(addon.__name__ + ".export")
        try:
            exported = export.export_gltf(bpy.context, os.path.abspath(args.gltf))
        except (ValueError, OSError, RuntimeError) as e:
            print(f"blender_bake: --gltf: {e}", file=sys.stderr)
            return 1
        for w in exported.warnings:
            print(f"blender_bake: warning: {w}", file=sys.stderr)
        print(f"blender_bake: exported {len(exported.objects)} object(s) in {exported.seconds:.1f} s -> {exported.filepath}")
    return 0


def main(argv=None) -> int:
    if argv is None and in_blender():
        argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
        try:
            args = parse(argv, blend_required=False)
        except SystemExit as e:
            return int(e.code or 0)
        return run(args)
    try:
        args = parse(sys.argv[1:] if argv is None else argv, blend_required=True)
    except SystemExit as e:
        return int(e.code or 0)
    import bpy
    if not os.path.isfile(args.blend):
        print(f"blender_bake: no such file: {args.blend}", file=sys.stderr)
        return 2
    bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend))
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
