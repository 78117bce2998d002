#!/usr/bin/env python3
"""Peak memory of a bake against photons and triangles, beside the engine's estimate.

Writes synthetic terrain scenes (a sun over a bumpy grid of N triangles with lightmap UVs) as
.glb files, bakes each with the CLI in its own process and reads the measured peak resident set
and the estimate from report.json. Prints a Markdown table (the README's memory table).

    python3 scripts/bench_memory.py [--cli target/release/photonbake] [--quick]
"""

import argparse
import json
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def terrain_glb(path: Path, triangles: int) -> None:
    """A (k × k)-quad bumpy grid, 100 m across, with TEXCOORD_1 = its planar UVs, lit by a sun."""
    k = max(1, int(round((triangles / 2) ** 0.5)))
    xs = np.linspace(-50.0, 50.0, k + 1, dtype=np.float32)
    gx, gz = np.meshgrid(xs, xs)
    gy = (np.sin(gx * 0.3) * np.cos(gz * 0.2) * 2.0).astype(np.float32)
    pos = np.stack([gx, gy, gz], axis=-1).reshape(-1, 3)
    uv = np.stack([(gx + 50.0) / 100.0, (gz + 50.0) / 100.0], axis=-1).reshape(-1, 2).astype(np.float32)
    uv = uv * 0.98 + 0.01
    i = np.arange(k + 1, dtype=np.uint32)
    a = (i[:-1, None] * (k + 1) + i[None, :-1]).reshape(-1)
    b, c, d = a + 1, a + (k + 1), a + (k + 2)
    idx = np.stack([np.stack([a, c, b], -1), np.stack([b, c, d], -1)], 1).reshape(-1).astype(np.uint32)
    blobs = [pos.tobytes(), uv.tobytes(), uv.tobytes(), idx.tobytes()]
    views, accessors, offset = [], [], 0
    for n, (blob, typ, ctype, count) in enumerate(
        [(blobs[0], "VEC3", 5126, len(pos)), (blobs[1], "VEC2", 5126, len(uv)), (blobs[2], "VEC2", 5126, len(uv)), (blobs[3], "SCALAR", 5125, len(idx))]
    ):
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(blob)})
        acc = {"bufferView": n, "componentType": ctype, "count": count, "type": typ}
        if n == 0:
            acc["min"] = pos.min(0).tolist()
            acc["max"] = pos.max(0).tolist()
        accessors.append(acc)
        offset += (len(blob) + 3) & ~3
    binary = b"".join(blob + b"\0" * (((len(blob) + 3) & ~3) - len(blob)) for blob in blobs)
    doc = {
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "directional", "intensity": 683.0 * 3.0, "name": "Sun"}]}},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [
            {"name": "Terrain", "mesh": 0},
            {"name": "Sun", "extensions": {"KHR_lights_punctual": {"light": 0}}, "rotation": [-0.5, 0.0, 0.0, 0.8660254]},
        ],
        "meshes": [{"name": "Terrain", "primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1, "TEXCOORD_1": 2}, "indices": 3, "material": 0}]}],
        "materials": [{"name": "ground", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0], "metallicFactor": 0.0, "roughness": 1.0}}],
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": views,
        "accessors": accessors,
    }
    js = json.dumps(doc).encode()
    js += b" " * (((len(js) + 3) & ~3) - len(js))
    total = 12 + 8 + len(js) + 8 + len(binary)
    with open(path, "wb") as f:
        f.write(struct.pack("<III", 0x46546C67, 2, total))
        f.write(struct.pack("<II", len(js), 0x4E4F534A) + js)
        f.write(struct.pack("<II", len(binary), 0x004E4942) + binary)


def bake(cli: str, scene: Path, out: Path, preset: str, photons: int, resolution: int) -> dict:
    cmd = [cli, "bake", str(scene), "--out", str(out), "--preset", preset, "--resolution", str(resolution), "--set", f"photons={photons}", "-q"]
    subprocess.run(cmd, check=True)
    r = json.loads((out / "report.json").read_text())
    return {"seconds": r["seconds_total"], "estimate": r["memory"]["estimate_bytes"], "peak": r["memory"]["peak_rss_bytes"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", default="target/release/photonbake")
    ap.add_argument("--quick", action="store_true", help="small cases only")
    args = ap.parse_args()
    mib = 1 << 20
    triangles = [20_000, 200_000, 2_000_000] if not args.quick else [20_000, 200_000]
    photons = [200_000, 2_000_000, 10_000_000] if not args.quick else [200_000, 2_000_000]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cases = [(t, photons[0]) for t in triangles] + [(triangles[0], p) for p in photons[1:]]
        for t, p in cases:
            scene = tmp / f"terrain_{t}.glb"
            if not scene.exists():
                terrain_glb(scene, t)
            r = bake(args.cli, scene, tmp / "out", "draft", p, 512)
            rows.append((t, p, r))
            print(f"{t} triangles, {p} photons: peak {r['peak'] / mib:.0f} MiB, estimate {r['estimate'] / mib:.0f} MiB, {r['seconds']:.1f} s", file=sys.stderr)
    print("| triangles | photons | peak RSS (MiB) | estimate (MiB) | estimate / peak | bake (s) |")
    print("|---:|---:|---:|---:|---:|---:|")
    for t, p, r in rows:
        print(f"| {t:,} | {p:,} | {r['peak'] / mib:.0f} | {r['estimate'] / mib:.0f} | {r['estimate'] / r['peak']:.2f} | {r['seconds']:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
