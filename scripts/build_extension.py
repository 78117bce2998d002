#!/usr/bin/env python3
"""Builds the Blender extension: dist/photonbake-<version>.zip, with the binding's wheel inside.

    python scripts/build_extension.py [--wheel PATH] [--dist DIR]

Without --wheel the binding is built with `maturin build --release -m rust/python/Cargo.toml`.
The add-on source (addon/) is copied to a staging folder, the wheel goes into its wheels/, the
manifest's `wheels` entry is rewritten with the wheel's real file name, and the zip is written
with the files at its root, as `blender --command extension build` does. It installs with
Blender's Install from Disk and with
`bpy.ops.extensions.package_install_files(filepath=ZIP, repo="user_default")`.
"""
import argparse
import fnmatch
import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(ROOT, "addon")
MANIFEST = "blender_manifest.toml"
REQUIRED = ("schema_version", "id", "version", "name", "tagline", "maintainer", "type",
            "blender_version_min", "license")
#: Entries of the source folder that never go into the package.
EXCLUDE = ("__pycache__", "*.pyc", ".gitignore", "wheels", ".pytest_cache")
#: A fixed time stamp, so that two builds of the same files give the same zip.
ZIP_TIME = (2024, 1, 1, 0, 0, 0)


def read_manifest(folder: str) -> dict:
    with open(os.path.join(folder, MANIFEST), "rb") as f:
        return tomllib.load(f)


def wheel_platform(name: str) -> str:
    tag = name[:-4].split("-")[-1]
    if "manylinux" in tag or "linux_x86_64" in tag:
        return "linux-x64" if "x86_64" in tag else "linux-arm64"
    if tag.startswith("win"):
        return "windows-x64" if "amd64" in tag else "windows-arm64"
    if tag.startswith("macosx"):
        return "macos-arm64" if "arm64" in tag else "macos-x64"
    if tag == "any":
        return "any"
    raise ValueError(f"{name}: unknown platform tag '{tag}'")


def validate(folder: str) -> dict:
    """Checks a staged package: the manifest's required keys, its id and type, and that every
    listed wheel exists and suits the listed platforms. Returns the manifest."""
    m = read_manifest(folder)
    missing = [k for k in REQUIRED if k not in m]
    if missing:
        raise ValueError(f"{MANIFEST}: missing {', '.join(missing)}")
    if m["type"] != "add-on" or not os.path.exists(os.path.join(folder, "__init__.py")):
        raise ValueError("an add-on needs type = \"add-on\" and an __init__.py")
    for w in m.get("wheels", []):
        path = os.path.normpath(os.path.join(folder, w))
        if not os.path.isfile(path):
            raise ValueError(f"{MANIFEST}: wheel {w} is not in the package")
        plat = wheel_platform(os.path.basename(path))
        if plat != "any" and plat not in m.get("platforms", [plat]):
            raise ValueError(f"{MANIFEST}: wheel {w} is for {plat}, not one of {m['platforms']}")
    return m


def build_wheel(out_dir: str) -> str:
    """Builds the binding with maturin and returns the wheel's path."""
    if shutil.which("maturin") is None:
        raise SystemExit("maturin is not installed: install it (pip install maturin) or pass --wheel PATH")
    cmd = ["maturin", "build", "--release", "-m", os.path.join(ROOT, "rust", "python", "Cargo.toml"), "--out", out_dir]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT)
    wheels = sorted(glob.glob(os.path.join(out_dir, "photonbake-*.whl")), key=os.path.getmtime)
    if not wheels:
        raise SystemExit(f"maturin wrote no wheel into {out_dir}")
    return wheels[-1]


def _excluded(name: str) -> bool:
    return any(fnmatch.fnmatch(name, p) for p in EXCLUDE)


def stage(wheel: str, staging: str) -> dict:
    """Copies addon/ to `staging`, adds the wheel and rewrites the manifest's `wheels` entry."""
    shutil.copytree(ADDON, staging, ignore=lambda d, names: [n for n in names if _excluded(n)])
    os.makedirs(os.path.join(staging, "wheels"), exist_ok=True)
    name = os.path.basename(wheel)
    shutil.copy2(wheel, os.path.join(staging, "wheels", name))
    path = os.path.join(staging, MANIFEST)
    text = open(path, encoding="utf-8").read()
    entry = f'wheels = ["./wheels/{name}"]'
    text, n = re.subn(r"(?m)^wheels\s*=\s*\[[^\]]*\]", lambda _m: entry, text)
    if n == 0:
        text = text.rstrip("\n") + "\n\n" + entry + "\n"
    open(path, "w", encoding="utf-8").write(text)
    return validate(staging)


def write_zip(staging: str, zip_path: str):
    """Zips `staging` with its files at the zip's root (deterministic order and time stamps)."""
    os.makedirs(os.path.dirname(zip_path), exist_ok=True)
    tmp = zip_path + ".tmp"
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for dirpath, dirnames, filenames in os.walk(staging):
            dirnames.sort()
            for fn in sorted(filenames):
                full = os.path.join(dirpath, fn)
                rel = os.path.relpath(full, staging).replace(os.sep, "/")
                info = zipfile.ZipInfo(rel, ZIP_TIME)
                info.compress_type = zipfile.ZIP_STORED if fn.endswith(".whl") else zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                with open(full, "rb") as f:
                    z.writestr(info, f.read())
    os.replace(tmp, zip_path)


def build(wheel: str = None, dist: str = None) -> str:
    """Builds the extension zip and returns its path."""
    dist = dist or os.path.join(ROOT, "dist")
    version = read_manifest(ADDON)["version"]
    with tempfile.TemporaryDirectory(prefix="photonbake-ext-") as tmp:
        if wheel is None:
            wheel = build_wheel(os.path.join(tmp, "wheel"))
        if not os.path.isfile(wheel):
            raise SystemExit(f"no such wheel: {wheel}")
        staging = os.path.join(tmp, "photonbake")
        m = stage(os.path.abspath(wheel), staging)
        zip_path = os.path.join(dist, f"{m['id']}-{version}.zip")
        write_zip(staging, zip_path)
    return zip_path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--wheel", help="use this wheel of the binding instead of building one with maturin")
    ap.add_argument("--dist", help="output folder (default: dist/ in the repository)")
    a = ap.parse_args(argv)
    path = build(a.wheel, a.dist)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
