#!/usr/bin/env python3
"""Write a small synthetic .glb that looks like what the baker exports.

Three axis-aligned quads (a floor, a back wall and a left wall, the open box
faces +z), each with its own material, TEXCOORD_0 and TEXCOORD_1, and its own
8-bit sRGB lightmap PNG holding a smooth gradient, referenced through

    materials[i].extensions.MOZ_lightmap = {"index": t, "texCoord": 1,
                                            "intensity": <not 1>}

The left wall also has a base-colour texture (a smooth sRGB gradient) times a
non-white baseColorFactor, and its node carries a rotation + translation, so
node transforms are exercised too.  TEXCOORD_1 maps each quad onto an
off-centre, transposed sub-rectangle of its lightmap, so sampling the
lightmap with TEXCOORD_0 by mistake gives visibly different values.

Usage:  python3 tests/web/make_test_glb.py [out.glb]   (default tests/web/out/test_lightmap.glb)
numpy + standard library; Pillow is used for PNG encoding when installed.
"""

from __future__ import annotations

import json
import math
import os
import struct
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from gltf_probe import encode_png  # noqa: E402

LIGHTMAP_SIZE = 64
BASE_TEX_SIZE = 32

# name, world-space centre (for documentation), base colour factor, intensity,
# lightmap gradient parameters, whether it has a base-colour texture
QUADS = [
    {
        "name": "Floor",
        "centre": [0.0, 0.0, 0.0],
        "u": [1.0, 0.0, 0.0], "v": [0.0, 0.0, -1.0],      # normal u x v = +y
        "node": {},                                       # identity transform
        "base": [0.8, 0.78, 0.75, 1.0],
        "intensity": 3.7,
        "grad": (0.15, 0.55, 0.30, 0.45, 0.35, 0.25),
        "uv1_rect": (0.10, 0.30, 0.60, 0.90),            # u0, v0, u1, v1
        "textured": False,
    },
    {
        "name": "BackWall",
        "centre": [0.0, 1.0, -1.0],
        "u": [1.0, 0.0, 0.0], "v": [0.0, 1.0, 0.0],       # normal +z
        "node": {},
        "base": [0.25, 0.55, 0.85, 1.0],
        "intensity": 2.5,
        "grad": (0.30, 0.40, 0.20, 0.50, 0.45, 0.30),
        "uv1_rect": (0.35, 0.05, 0.95, 0.55),
        "textured": False,
        # Its lightmap is RGBM (MOZ_lightmap.extras.encoding): linear RGB times alpha.
        "rgbm": True,
    },
    {
        "name": "LeftWall",
        # mesh built in its local z = 0 plane facing +z, then the node rotates
        # it +90 degrees about y (so it faces +x) and moves it to x = -1.
        "centre": [0.0, 0.0, 0.0],
        "u": [1.0, 0.0, 0.0], "v": [0.0, 1.0, 0.0],
        "node": {"rotation": [0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4)],
                 "translation": [-1.0, 1.0, 0.0]},
        "base": [0.9, 0.85, 1.0, 1.0],
        "intensity": 1.6,
        "grad": (0.45, 0.30, 0.25, 0.40, 0.20, 0.60),
        "uv1_rect": (0.20, 0.15, 0.80, 0.65),
        "textured": True,
    },
]


def lightmap_png(grad) -> bytes:
    """Smooth 8-bit sRGB gradient: r varies with x, g with y, b with both."""
    r0, r1, g0, g1, b0, b1 = grad
    n = LIGHTMAP_SIZE
    x = (np.arange(n) + 0.5)[None, :] / n
    y = (np.arange(n) + 0.5)[:, None] / n
    r = r0 + r1 * x + 0 * y
    g = g0 + g1 * y + 0 * x
    b = b0 + b1 * (0.5 + 0.5 * np.sin(4.0 * x - 3.0 * y + 0.5))
    img = np.stack([r, g, b], axis=-1)
    return encode_png(np.round(np.clip(img, 0, 1) * 255).astype(np.uint8))


def lightmap_rgbm_png(grad) -> bytes:
    """The same gradient read as linear values, RGBM-encoded as photonbake writes it: M = the
    texel's largest channel rounded up to a code (alpha), RGB = value / M (linear)."""
    r0, r1, g0, g1, b0, b1 = grad
    n = LIGHTMAP_SIZE
    x = (np.arange(n) + 0.5)[None, :] / n
    y = (np.arange(n) + 0.5)[:, None] / n
    # A wider range than sRGB holds well: the gradient squared and cubed.
    c = np.stack([(r0 + r1 * x + 0 * y) ** 3, (g0 + g1 * y + 0 * x) ** 2,
                  (b0 + b1 * (0.5 + 0.5 * np.sin(4.0 * x - 3.0 * y + 0.5))) ** 3], axis=-1)
    c = np.clip(c, 0, 1)
    m = np.clip(np.ceil(c.max(axis=-1, keepdims=True) * 255), 1, 255)
    rgb = np.clip(np.round(c * 255 * 255 / m), 0, 255)
    return encode_png(np.concatenate([rgb, m], axis=-1).astype(np.uint8))


def base_texture_png() -> bytes:
    n = BASE_TEX_SIZE
    x = (np.arange(n) + 0.5)[None, :] / n
    y = (np.arange(n) + 0.5)[:, None] / n
    r = 0.95 - 0.35 * x + 0 * y
    g = 0.55 + 0.35 * y + 0 * x
    b = 0.40 + 0.30 * x * y
    img = np.stack([r, g, b], axis=-1)
    return encode_png(np.round(np.clip(img, 0, 1) * 255).astype(np.uint8))


class BinWriter:
    def __init__(self):
        self.data = bytearray()
        self.views = []
        self.accessors = []

    def view(self, payload: bytes, target=None) -> int:
        while len(self.data) % 4:
            self.data.append(0)
        bv = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(payload)}
        if target is not None:
            bv["target"] = target
        self.data += payload
        self.views.append(bv)
        return len(self.views) - 1

    def accessor(self, arr: np.ndarray, kind: str, target: int, minmax=False) -> int:
        if arr.dtype == np.float32:
            ctype = 5126
        elif arr.dtype == np.uint16:
            ctype = 5123
        else:
            raise TypeError(arr.dtype)
        bv = self.view(np.ascontiguousarray(arr).astype(arr.dtype.newbyteorder("<")).tobytes(), target)
        acc = {"bufferView": bv, "componentType": ctype, "count": int(arr.shape[0]), "type": kind}
        if minmax:
            acc["min"] = [float(v) for v in arr.min(axis=0)]
            acc["max"] = [float(v) for v in arr.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def build(path: str) -> dict:
    w = BinWriter()
    gl = {
        "asset": {"version": "2.0", "generator": "photonbake tests/web/make_test_glb.py"},
        "extensionsUsed": ["MOZ_lightmap"],
        "scene": 0,
        "scenes": [{"name": "TestScene", "nodes": []}],
        "nodes": [], "meshes": [], "materials": [], "textures": [], "images": [],
        "samplers": [
            # 0: lightmaps, clamped
            {"magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071},
            # 1: base colour, repeat
            {"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497},
        ],
    }

    def add_texture(png: bytes, sampler: int, name: str) -> int:
        bv = w.view(png)
        gl["images"].append({"name": name, "bufferView": bv, "mimeType": "image/png"})
        gl["textures"].append({"sampler": sampler, "source": len(gl["images"]) - 1})
        return len(gl["textures"]) - 1

    for q in QUADS:
        c, u, v = (np.array(q[k], np.float64) for k in ("centre", "u", "v"))
        n = np.cross(u, v)
        # A B C D: bottom-left, bottom-right, top-right, top-left (in u, v)
        pos = np.array([c - u - v, c + u - v, c + u + v, c - u + v], np.float32)
        nrm = np.tile(n.astype(np.float32), (4, 1))
        # TEXCOORD_0: whole texture, glTF v = 0 at the top (image row 0)
        uv0 = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)
        # TEXCOORD_1: transposed off-centre sub-rectangle of the lightmap
        a0, b0, a1, b1 = q["uv1_rect"]
        uv1 = np.array([[a0, b0], [a0, b1], [a1, b1], [a1, b0]], np.float32)
        idx = np.array([0, 1, 2, 0, 2, 3], np.uint16)

        attrs = {
            "POSITION": w.accessor(pos, "VEC3", 34962, minmax=True),
            "NORMAL": w.accessor(nrm, "VEC3", 34962),
            "TEXCOORD_0": w.accessor(uv0, "VEC2", 34962),
            "TEXCOORD_1": w.accessor(uv1, "VEC2", 34962),
        }
        ind = w.accessor(idx, "SCALAR", 34963)

        rgbm = q.get("rgbm", False)
        lm_tex = add_texture((lightmap_rgbm_png if rgbm else lightmap_png)(q["grad"]), 0, f"{q['name']}_lightmap")
        lightmap = {"index": lm_tex, "texCoord": 1, "intensity": q["intensity"]}
        if rgbm:
            lightmap["extras"] = {"encoding": "RGBM"}
        pbr = {"baseColorFactor": q["base"], "metallicFactor": 0.0, "roughnessFactor": 1.0}
        if q["textured"]:
            pbr["baseColorTexture"] = {"index": add_texture(base_texture_png(), 1, f"{q['name']}_base"),
                                       "texCoord": 0}
        gl["materials"].append({
            "name": f"{q['name']}_mat",
            "pbrMetallicRoughness": pbr,
            "extensions": {"MOZ_lightmap": lightmap},
        })
        gl["meshes"].append({"name": q["name"], "primitives": [
            {"attributes": attrs, "indices": ind, "material": len(gl["materials"]) - 1, "mode": 4}]})
        node = {"name": q["name"], "mesh": len(gl["meshes"]) - 1}
        node.update(q["node"])
        gl["nodes"].append(node)
        gl["scenes"][0]["nodes"].append(len(gl["nodes"]) - 1)

    while len(w.data) % 4:
        w.data.append(0)
    gl["bufferViews"] = w.views
    gl["accessors"] = w.accessors
    gl["buffers"] = [{"byteLength": len(w.data)}]

    js = json.dumps(gl, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    body = (struct.pack("<II", len(js), 0x4E4F534A) + js
            + struct.pack("<II", len(w.data), 0x004E4942) + bytes(w.data))
    out = struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "wb") as f:
        f.write(out)
    return gl


def main(argv):
    here = os.path.dirname(os.path.abspath(__file__))
    path = argv[1] if len(argv) > 1 else os.path.join(here, "out", "test_lightmap.glb")
    build(path)
    print(path)


if __name__ == "__main__":
    main(sys.argv)
