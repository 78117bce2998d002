#!/usr/bin/env bash
# Long mutation run of the glTF loader (the test suite runs 3000 cases):
#   scripts/mutate_gltf.sh [cases] [seed]
set -euo pipefail
cd "$(dirname "$0")/.."
PHOTONBAKE_MUTATIONS="${1:-1000000}" PHOTONBAKE_MUTATION_SEED="${2:-1}" \
  cargo test --release -p photonbake --test gltf_mutation -- --nocapture
