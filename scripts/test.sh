#!/usr/bin/env bash
# Installs what the tests need and runs every test: the Rust engine and CLI, the Python
# binding, the agreement with Cycles, the Blender extension inside real Blender (the bpy
# module), and the browser viewer in headless Chromium.
#
#     bash scripts/test.sh            # everything
#     SKIP_INSTALL=1 bash scripts/test.sh   # when the packages are already installed
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

step() { printf '\n== %s\n' "$*"; }

if [ -z "${SKIP_INSTALL:-}" ]; then
    step "system packages"
    if ! command -v chromium >/dev/null 2>&1; then
        if [ "$(id -u)" = 0 ]; then
            apt-get update -qq && apt-get install -y -qq chromium >/dev/null
        else
            sudo apt-get update -qq && sudo apt-get install -y -qq chromium >/dev/null
        fi
    fi
    step "python packages"
    python3 -m pip install -q --disable-pip-version-check "bpy==5.0.1" "numpy<2" openexr pytest "maturin>=1.5,<2" pillow
    step "npm packages (web viewer)"
    (cd web && npm ci --no-audit --no-fund --loglevel=error)
fi

step "rust tests"
cargo test --release --workspace

step "build: CLI, Python wheel, Blender extension"
cargo build --release -p photonbake-cli
rm -rf target/wheels
maturin build --release -m rust/python/Cargo.toml -o target/wheels --quiet
wheel=$(ls target/wheels/photonbake-*.whl | head -1)
python3 -m pip install -q --disable-pip-version-check --force-reinstall --no-deps "$wheel"
python3 scripts/build_extension.py --wheel "$wheel"

step "python tests: binding, agreement with Cycles, Blender extension, browser viewer"
PHOTONBAKE_CLI="$root/target/release/photonbake" PHOTONBAKE_WHEEL="$root/$wheel" python3 -m pytest tests -q -rs
