"""pytest setup of the add-on tests: real Blender (the bpy module), the extension built from this
checkout and installed the way a user installs it.

- BLENDER_USER_RESOURCES points at a temporary folder before bpy is imported, so the tests never
  touch a real Blender configuration.
- The extension zip is built by scripts/build_extension.py, with the wheel in PHOTONBAKE_WHEEL
  when that is set (else the script builds one with maturin), and installed with
  bpy.ops.extensions.package_install_files(repo="user_default", enable_on_install=True).
- Every test starts from an empty file (read_homefile with the factory startup, which keeps the
  add-on enabled).
"""
import importlib
import os
import sys
import tempfile

import pytest

_USER = tempfile.mkdtemp(prefix="photonbake-blender-user-")
os.environ["BLENDER_USER_RESOURCES"] = _USER

import bpy  # noqa: E402  (must come after BLENDER_USER_RESOURCES)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = os.path.join(ROOT, "scripts")
REFERENCE = os.path.abspath(os.path.join(ROOT, "..", "shared", "reference"))
if not os.path.isdir(REFERENCE):
    REFERENCE = "/work/shared/reference"
sys.path.insert(0, SCRIPTS)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import build_extension  # noqa: E402

ADDON_MODULE = "bl_ext.user_default.photonbake"
_STATE = {}


def _install():
    dist = tempfile.mkdtemp(prefix="photonbake-dist-")
    wheel = os.environ.get("PHOTONBAKE_WHEEL") or None
    zip_path = build_extension.build(wheel=wheel, dist=dist)
    result = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
    assert result == {"FINISHED"}, result
    _STATE["zip"] = zip_path
    _STATE["user"] = _USER


def pytest_configure(config):
    _install()
    # Without __init__.py files every conftest.py is imported as the module `conftest`, the last
    # one winning; tests/conftest.py's tests import it by that name, so give it back to them.
    # (These tests import what they share from blender_helpers, never from conftest.)
    here = os.path.abspath(__file__)
    for plugin in config.pluginmanager.get_plugins():
        path = getattr(plugin, "__file__", None)
        if path and os.path.basename(path) == "conftest.py" and os.path.abspath(path) != here \
                and os.path.dirname(os.path.abspath(path)) == os.path.dirname(os.path.dirname(here)):
            sys.modules["conftest"] = plugin


@pytest.fixture(scope="session")
def extension_zip():
    return _STATE["zip"]


@pytest.fixture(scope="session")
def user_resources():
    return _STATE["user"]


@pytest.fixture
def addon():
    """The installed add-on package (bl_ext.user_default.photonbake)."""
    return importlib.import_module(ADDON_MODULE)


@pytest.fixture
def mod(addon):
    """The add-on's submodules by name: mod.operators, mod.extract, …"""
    class Modules:
        def __getattr__(self, name):
            return importlib.import_module(f"{ADDON_MODULE}.{name}")
    return Modules()


@pytest.fixture(autouse=True)
def fresh_file():
    """Each test starts from an empty, unsaved file."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    yield


@pytest.fixture
def reference():
    if not os.path.isdir(REFERENCE):
        pytest.skip("shared/reference is not available")
    return REFERENCE
