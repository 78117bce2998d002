"""The extension package: its layout, Blender's own validation, the install, register/unregister."""
import os
import subprocess
import sys
import tomllib
import zipfile

import addon_utils
import bpy
import pytest

import build_extension

EXPECTED_FILES = {"__init__.py", "blender_manifest.toml", "params.py", "naming.py", "convert.py", "node_walk.py", "node_values.py",
                  "properties.py", "extract.py", "apply.py", "operators.py", "panels.py", "preview.py",
                  "export.py"}


def test_zip_has_the_files_at_its_root_and_the_real_wheel_name(extension_zip):
    assert os.path.basename(extension_zip) == "photonbake-0.1.0.zip"
    with zipfile.ZipFile(extension_zip) as z:
        names = set(z.namelist())
        manifest = tomllib.loads(z.read("blender_manifest.toml").decode())
    assert EXPECTED_FILES <= names, EXPECTED_FILES - names
    assert not any("__pycache__" in n or n.endswith(".pyc") for n in names)
    wheels = [n for n in names if n.startswith("wheels/") and n.endswith(".whl")]
    assert len(wheels) == 1
    assert manifest["wheels"] == ["./" + wheels[0]]
    assert {k: manifest[k] for k in ("schema_version", "id", "version", "name", "type", "blender_version_min",
                                     "license", "platforms")} == {
        "schema_version": "1.0.0", "id": "photonbake", "version": "0.1.0", "name": "photonbake", "type": "add-on",
        "blender_version_min": "4.2.0", "license": ["SPDX:GPL-3.0-or-later"], "platforms": ["linux-x64"]}
    assert manifest["maintainer"] and manifest["tagline"]


def test_blenders_own_validator_accepts_the_zip(extension_zip):
    cli = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
    assert os.path.isfile(cli)
    r = subprocess.run([sys.executable, cli, "validate", extension_zip], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Success" in r.stdout


def test_build_rejects_a_wheel_for_another_platform(tmp_path):
    bad = tmp_path / "photonbake-0.1.0-cp311-abi3-win_amd64.whl"
    bad.write_bytes(b"not really a wheel")
    with pytest.raises(ValueError, match="windows-x64"):
        build_extension.build(wheel=str(bad), dist=str(tmp_path / "dist"))
    assert not (tmp_path / "dist" / "photonbake-0.1.0.zip").exists()


def test_installed_and_enabled_with_its_wheel(addon, user_resources):
    assert "bl_ext.user_default.photonbake" in bpy.context.preferences.addons
    site = os.path.join(user_resources, "extensions", ".local", "lib",
                        f"python{sys.version_info.major}.{sys.version_info.minor}", "site-packages")
    assert os.path.isfile(os.path.join(site, "photonbake", "__init__.py")), os.listdir(site)
    assert os.path.isfile(os.path.join(user_resources, "extensions", "user_default", "photonbake",
                                       "blender_manifest.toml"))
    op = bpy.ops.photonbake.bake_lightmaps
    assert op.get_rna_type().name == "Bake Photon Lightmaps"
    assert hasattr(bpy.types, "PHOTONBAKE_PT_render") and hasattr(bpy.types, "PHOTONBAKE_PT_object")
    assert bpy.context.scene.photonbake.preset == "PRODUCTION"


def test_disable_and_enable_unregisters_and_registers_everything(addon):
    name = "bl_ext.user_default.photonbake"
    addon_utils.disable(name, default_set=True)
    try:
        assert not hasattr(bpy.types.Scene, "photonbake")
        assert not hasattr(bpy.types.Object, "photonbake")
        assert not hasattr(bpy.types, "PHOTONBAKE_PT_render")
        assert not hasattr(bpy.types, "PHOTONBAKE_OT_bake_lightmaps")
    finally:
        addon_utils.enable(name, default_set=True)
    assert hasattr(bpy.types.Scene, "photonbake")
    assert bpy.ops.photonbake.bake_lightmaps.get_rna_type().name == "Bake Photon Lightmaps"
    assert name in bpy.context.preferences.addons


def test_register_loops_over_one_class_tuple(addon):
    assert isinstance(addon.classes, tuple)
    names = [c.__name__ for c in addon.classes]
    assert names.index("PHOTONBAKE_PG_preview_slot") < names.index("PHOTONBAKE_PG_object")
    for cls in addon.classes:
        assert cls.is_registered, cls.__name__
