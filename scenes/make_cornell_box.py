"""Writes scenes/cornell_box.glb, the scene `photonbake` bakes when run without arguments.

    python scenes/make_cornell_box.py [OUT.glb]

A closed 2 m Cornell box (red wall at -x, green at +x), a tall grey box, a mirror ball and a
glass ball (IOR 1.5), lit by a 0.5 m emissive quad 10 cm below the ceiling. glTF is y-up.
Every diffuse object has lightmap UVs in TEXCOORD_1: one chart per face, on a grid, with a
gutter of 3 texels at 128 x 128. Only numpy and the standard library are needed.
"""
import json
import math
import struct
import sys
from pathlib import Path

import numpy as np

RES = 128
GUTTER = 3.0 / RES


def quad_faces_of_box(center, size, yaw_deg=0.0, inward=False):
    """Six quads (4 corners each, counter-clockwise seen from outside) of a box."""
    cx, cy, cz = center
    sx, sy, sz = (s / 2 for s in size)
    c = [np.array(v, dtype=np.float64) for v in [
        (-sx, -sy, -sz), (sx, -sy, -sz), (sx, sy, -sz), (-sx, sy, -sz),
        (-sx, -sy, sz), (sx, -sy, sz), (sx, sy, sz), (-sx, sy, sz)]]
    faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (3, 7, 6, 2), (0, 4, 7, 3), (1, 2, 6, 5)]
    a = math.radians(yaw_deg)
    rot = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    out = []
    for f in faces:
        q = [rot @ c[i] + np.array([cx, cy, cz]) for i in f]
        if inward:
            q = q[::-1]
        out.append(q)
    return out


def chart_grid(n_faces):
    k = math.ceil(math.sqrt(n_faces))
    cells = []
    for i in range(n_faces):
        gx, gy = i % k, i // k
        u0, v0 = gx / k + GUTTER, gy / k + GUTTER
        u1, v1 = (gx + 1) / k - GUTTER, (gy + 1) / k - GUTTER
        cells.append(((u0, v0), (u1, v0), (u1, v1), (u0, v1)))
    return cells


def mesh_from_quads(quads, materials):
    """Flat-shaded triangles with per-face lightmap charts; one primitive per material."""
    cells = chart_grid(len(quads))
    prims = {}
    for q, cell, mat in zip(quads, cells, materials):
        n = np.cross(q[1] - q[0], q[2] - q[0])
        n /= np.linalg.norm(n)
        p = prims.setdefault(mat, {"pos": [], "nrm": [], "uv0": [], "uv1": [], "idx": []})
        base = len(p["pos"])
        for corner, uv in zip(q, cell):
            p["pos"].append(corner)
            p["nrm"].append(n)
            p["uv0"].append(uv)
            p["uv1"].append(uv)
        p["idx"] += [base, base + 1, base + 2, base, base + 2, base + 3]
    return prims


def uv_sphere(center, radius, rings=24, segments=48):
    pos, nrm, uv0, idx = [], [], [], []
    for i in range(rings + 1):
        th = math.pi * i / rings
        for j in range(segments + 1):
            ph = 2 * math.pi * j / segments
            n = np.array([math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph)])
            pos.append(np.array(center) + radius * n)
            nrm.append(n)
            uv0.append((j / segments, i / rings))
    for i in range(rings):
        for j in range(segments):
            a, b = i * (segments + 1) + j, (i + 1) * (segments + 1) + j
            if i > 0:  # the triangle at the north pole would be degenerate
                idx += [a, a + 1, b]
            if i < rings - 1:  # and this one at the south pole
                idx += [b, a + 1, b + 1]
    return {"pos": pos, "nrm": nrm, "uv0": uv0, "idx": idx}


class Glb:
    def __init__(self):
        self.bin = bytearray()
        self.gltf = {"asset": {"version": "2.0", "generator": "photonbake scenes/make_cornell_box.py"},
                     "scene": 0, "scenes": [{"name": "Scene", "nodes": []}], "nodes": [], "meshes": [],
                     "materials": [], "accessors": [], "bufferViews": [],
                     "extensionsUsed": ["KHR_materials_emissive_strength", "KHR_materials_specular",
                                        "KHR_materials_transmission", "KHR_materials_ior"]}

    def accessor(self, data, kind, target):
        arr = np.asarray(data, dtype=np.uint32 if kind == "SCALAR" else np.float32)
        while len(self.bin) % 4:
            self.bin.append(0)
        off = len(self.bin)
        self.bin += arr.tobytes()
        self.gltf["bufferViews"].append({"buffer": 0, "byteOffset": off, "byteLength": arr.nbytes, "target": target})
        acc = {"bufferView": len(self.gltf["bufferViews"]) - 1, "componentType": 5125 if kind == "SCALAR" else 5126,
               "count": len(arr), "type": kind}
        if kind == "VEC3" and target == 34962:
            acc["min"] = arr.min(axis=0).tolist()
            acc["max"] = arr.max(axis=0).tolist()
        self.gltf["accessors"].append(acc)
        return len(self.gltf["accessors"]) - 1

    def material(self, name, color, metallic=0.0, roughness=1.0, emission=None, strength=1.0,
                 transmission=0.0, ior=1.5, specular=0.0):
        m = {"name": name, "doubleSided": True,
             "pbrMetallicRoughness": {"baseColorFactor": [*color, 1.0], "metallicFactor": metallic,
                                      "roughnessFactor": roughness}, "extensions": {}}
        if specular != 1.0:
            m["extensions"]["KHR_materials_specular"] = {"specularFactor": specular}
        if emission:
            m["emissiveFactor"] = list(emission)
            m["extensions"]["KHR_materials_emissive_strength"] = {"emissiveStrength": strength}
        if transmission:
            m["extensions"]["KHR_materials_transmission"] = {"transmissionFactor": transmission}
            m["extensions"]["KHR_materials_ior"] = {"ior": ior}
        self.gltf["materials"].append(m)
        return len(self.gltf["materials"]) - 1

    def mesh(self, name, prims):
        out = []
        for mat, p in prims.items():
            attrs = {"POSITION": self.accessor(p["pos"], "VEC3", 34962),
                     "NORMAL": self.accessor(p["nrm"], "VEC3", 34962),
                     "TEXCOORD_0": self.accessor(p["uv0"], "VEC2", 34962)}
            if "uv1" in p:
                attrs["TEXCOORD_1"] = self.accessor(p["uv1"], "VEC2", 34962)
            out.append({"attributes": attrs, "indices": self.accessor(p["idx"], "SCALAR", 34963), "material": mat})
        self.gltf["meshes"].append({"name": name, "primitives": out})
        self.gltf["nodes"].append({"name": name, "mesh": len(self.gltf["meshes"]) - 1})
        self.gltf["scenes"][0]["nodes"].append(len(self.gltf["nodes"]) - 1)

    def write(self, path):
        while len(self.bin) % 4:
            self.bin.append(0)
        self.gltf["buffers"] = [{"byteLength": len(self.bin)}]
        js = json.dumps(self.gltf, separators=(",", ":")).encode()
        js += b" " * ((4 - len(js) % 4) % 4)
        total = 12 + 8 + len(js) + 8 + len(self.bin)
        with open(path, "wb") as f:
            f.write(struct.pack("<III", 0x46546C67, 2, total))
            f.write(struct.pack("<II", len(js), 0x4E4F534A) + js)
            f.write(struct.pack("<II", len(self.bin), 0x004E4942) + bytes(self.bin))


def main(out):
    g = Glb()
    grey = g.material("grey", (0.8, 0.8, 0.8))
    red = g.material("red", (0.75, 0.1, 0.08))
    green = g.material("green", (0.1, 0.7, 0.15))
    mirror = g.material("mirror", (0.95, 0.95, 0.95), metallic=1.0, roughness=0.0, specular=1.0)
    glass = g.material("glass", (1.0, 1.0, 1.0), roughness=0.0, transmission=1.0, ior=1.5, specular=1.0)
    emitter = g.material("emitter", (0.0, 0.0, 0.0), emission=(1.0, 1.0, 1.0), strength=25.0)

    room = quad_faces_of_box((0, 1, 0), (2, 2, 2), inward=True)
    # Faces in order -z, +z, -y (floor), +y (ceiling), -x, +x.
    g.mesh("Room", mesh_from_quads(room, [grey, grey, grey, grey, red, green]))
    g.mesh("TallBox", mesh_from_quads(quad_faces_of_box((-0.35, 0.6, 0.3), (0.6, 1.2, 0.6), yaw_deg=20), [grey] * 6))
    g.mesh("MirrorBall", {mirror: uv_sphere((0.45, 0.3, -0.1), 0.3)})
    g.mesh("GlassBall", {glass: uv_sphere((0.1, 0.25, -0.55), 0.25)})
    light = [[np.array(v, dtype=np.float64) for v in [(-0.25, 1.9, -0.25), (-0.25, 1.9, 0.25), (0.25, 1.9, 0.25), (0.25, 1.9, -0.25)]]]
    lp = mesh_from_quads(light, [emitter])
    for p in lp.values():
        del p["uv1"]
    g.mesh("LightQuad", lp)
    g.write(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else str(Path(__file__).with_name("cornell_box.glb")))
