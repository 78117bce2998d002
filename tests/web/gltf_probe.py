"""Generic glTF 2.0 (.glb) helpers for checking what the web viewer shows.

Only numpy and the standard library are required; Pillow is used for PNG
decoding when it is installed, otherwise a small built-in decoder handles
8-bit non-interlaced PNGs (grey, grey+alpha, RGB, RGBA, palette).

The central function is :func:`expected_color`: given a .glb, the name of a
node and a world-space point on that node's surface, it returns the linear
RGB colour the viewer must display there::

    base = baseColorFactor * srgb_to_linear(baseColorTexture @ its texCoord)
           (* COLOR_0 if the primitive has vertex colours, as three.js does)
    V    = srgb_to_linear(MOZ_lightmap texture @ its texCoord) * intensity
           (RGBM, MOZ_lightmap.extras.encoding: linear texture.rgb * texture.a * intensity)
    rgb  = base.rgb * V

Textures are sampled bilinearly in *linear* space (the GPU decodes sRGB
before filtering) with the OpenGL texel-centre convention and the sampler's
wrap modes.  glTF UV (0,0) is the top-left of the image (first row in the
PNG), which is what three.js does with ``flipY = false``.

Not handled (raise or are ignored, documented here so nobody is surprised):
KHR_texture_transform, sparse accessors, morph targets / skinning, mip-map
minification (the probe should look at surfaces roughly head-on and close).
"""

from __future__ import annotations

import base64
import io
import json
import math
import os
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

GLB_MAGIC = 0x46546C67
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942

_COMPONENT = {
    5120: np.int8,
    5121: np.uint8,
    5122: np.int16,
    5123: np.uint16,
    5125: np.uint32,
    5126: np.float32,
}
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}

# sampler wrap modes
REPEAT, CLAMP_TO_EDGE, MIRRORED_REPEAT = 10497, 33071, 33648


# --------------------------------------------------------------------------
# colour
# --------------------------------------------------------------------------

def srgb_to_linear(c):
    """sRGB transfer function (IEC 61966-2-1) decode, on values in [0, 1]."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c):
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)


# --------------------------------------------------------------------------
# PNG
# --------------------------------------------------------------------------

def decode_png(data: bytes) -> np.ndarray:
    """Decode a PNG to a uint8 array of shape (H, W, 4) (RGBA)."""
    try:
        from PIL import Image  # type: ignore

        with Image.open(io.BytesIO(data)) as im:
            return np.asarray(im.convert("RGBA"), dtype=np.uint8).copy()
    except ImportError:
        return _decode_png_builtin(data)


def _decode_png_builtin(data: bytes) -> np.ndarray:
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    pos, idat, plte, trns = 8, [], None, None
    width = height = depth = ctype = interlace = None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        tag = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if tag == b"IHDR":
            width, height, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
        elif tag == b"PLTE":
            plte = np.frombuffer(body, np.uint8).reshape(-1, 3)
        elif tag == b"tRNS":
            trns = np.frombuffer(body, np.uint8)
        elif tag == b"IDAT":
            idat.append(body)
        elif tag == b"IEND":
            break
    if depth != 8 or interlace:
        raise ValueError("built-in PNG decoder: only 8-bit non-interlaced PNGs")
    nch = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}[ctype]
    raw = zlib.decompress(b"".join(idat))
    stride = width * nch
    out = np.zeros((height, stride), np.int32)
    prev = np.zeros(stride, np.int32)
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, np.uint8, stride, y * (stride + 1) + 1).astype(np.int32)
        cur = np.zeros(stride, np.int32)
        if f == 0:
            cur = line
        elif f == 2:
            cur = (line + prev) & 255
        else:
            for i in range(stride):
                a = cur[i - nch] if i >= nch else 0
                b = prev[i]
                c = prev[i - nch] if i >= nch else 0
                if f == 1:
                    p = a
                elif f == 3:
                    p = (a + b) >> 1
                else:  # Paeth
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[i] = (line[i] + p) & 255
        out[y] = cur
        prev = cur
    px = out.reshape(height, width, nch).astype(np.uint8)
    rgba = np.full((height, width, 4), 255, np.uint8)
    if ctype == 0:
        rgba[..., :3] = px
    elif ctype == 4:
        rgba[..., :3] = px[..., :1]
        rgba[..., 3] = px[..., 1]
    elif ctype == 2:
        rgba[..., :3] = px
    elif ctype == 6:
        rgba = px
    else:  # palette
        idx = px[..., 0]
        rgba[..., :3] = plte[idx]
        if trns is not None:
            alpha = np.full(256, 255, np.uint8)
            alpha[: len(trns)] = trns
            rgba[..., 3] = alpha[idx]
    return rgba


def encode_png(rgb: np.ndarray) -> bytes:
    """Encode a uint8 (H, W, 3|4) array as PNG (Pillow if present, else zlib)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    try:
        from PIL import Image  # type: ignore

        buf = io.BytesIO()
        Image.fromarray(rgb).save(buf, format="PNG")
        return buf.getvalue()
    except ImportError:
        pass
    h, w, n = rgb.shape
    ctype = {3: 2, 4: 6}[n]
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(tag, body):
        return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, ctype, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


# --------------------------------------------------------------------------
# GLB container
# --------------------------------------------------------------------------

@dataclass
class Gltf:
    json: dict
    bin: bytes
    base_dir: str
    _image_cache: dict = field(default_factory=dict)

    # ---- buffers / accessors ------------------------------------------------
    def buffer_bytes(self, index: int) -> bytes:
        buf = self.json["buffers"][index]
        uri = buf.get("uri")
        if uri is None:
            return self.bin
        return _read_uri(uri, self.base_dir)

    def buffer_view_bytes(self, index: int) -> bytes:
        bv = self.json["bufferViews"][index]
        data = self.buffer_bytes(bv["buffer"])
        off = bv.get("byteOffset", 0)
        return data[off:off + bv["byteLength"]]

    def accessor(self, index: int) -> np.ndarray:
        """Accessor as float64 array of shape (count, ncomp); normalized
        integer accessors are mapped to [0, 1] / [-1, 1] as the spec says."""
        acc = self.json["accessors"][index]
        if "sparse" in acc:
            raise NotImplementedError("sparse accessors")
        dtype = np.dtype(_COMPONENT[acc["componentType"]]).newbyteorder("<")
        n = _NCOMP[acc["type"]]
        count = acc["count"]
        if "bufferView" not in acc:
            return np.zeros((count, n))
        bv = self.json["bufferViews"][acc["bufferView"]]
        raw = self.buffer_view_bytes(acc["bufferView"])
        off = acc.get("byteOffset", 0)
        stride = bv.get("byteStride", dtype.itemsize * n)
        out = np.empty((count, n), dtype)
        for i in range(count):  # strided read; meshes here are small
            out[i] = np.frombuffer(raw, dtype, n, off + i * stride)
        out = out.astype(np.float64)
        if acc.get("normalized"):
            info = np.iinfo(dtype)
            out = np.maximum(out / info.max, -1.0)
        return out

    # ---- images -------------------------------------------------------------
    def image_rgba(self, image_index: int) -> np.ndarray:
        if image_index not in self._image_cache:
            img = self.json["images"][image_index]
            if "bufferView" in img:
                data = self.buffer_view_bytes(img["bufferView"])
            else:
                data = _read_uri(img["uri"], self.base_dir)
            mime = img.get("mimeType", "")
            if mime and mime != "image/png" and not data.startswith(b"\x89PNG"):
                # JPEG etc. need Pillow
                from PIL import Image  # type: ignore

                with Image.open(io.BytesIO(data)) as im:
                    arr = np.asarray(im.convert("RGBA"), np.uint8).copy()
            else:
                arr = decode_png(data)
            self._image_cache[image_index] = arr
        return self._image_cache[image_index]

    def texture_sample(self, texture_index: int, uv, srgb: bool) -> np.ndarray:
        """Bilinear sample of a texture at glTF uv -> linear RGBA (float64)."""
        tex = self.json["textures"][texture_index]
        src = tex.get("source")
        if src is None:
            raise ValueError(f"texture {texture_index} has no PNG/JPEG source")
        rgba = self.image_rgba(src).astype(np.float64) / 255.0
        if srgb:
            rgba = np.concatenate([srgb_to_linear(rgba[..., :3]), rgba[..., 3:]], axis=-1)
        sampler = self.json.get("samplers", [{}])[tex["sampler"]] if "sampler" in tex else {}
        return bilinear(rgba, uv, sampler.get("wrapS", REPEAT), sampler.get("wrapT", REPEAT))

    # ---- scene graph --------------------------------------------------------
    def node_index(self, name: str) -> int:
        hits = [i for i, n in enumerate(self.json.get("nodes", [])) if n.get("name") == name]
        if not hits:
            names = [n.get("name") for n in self.json.get("nodes", [])]
            raise KeyError(f"no node named {name!r}; nodes: {names}")
        if len(hits) > 1:
            raise KeyError(f"several nodes named {name!r}")
        return hits[0]

    def world_matrix(self, node_index: int) -> np.ndarray:
        parents = {}
        for i, n in enumerate(self.json.get("nodes", [])):
            for c in n.get("children", []):
                parents[c] = i
        m = np.eye(4)
        i = node_index
        while i is not None:
            m = local_matrix(self.json["nodes"][i]) @ m
            i = parents.get(i)
        return m


def _read_uri(uri: str, base_dir: str) -> bytes:
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    from urllib.parse import unquote

    with open(os.path.join(base_dir, unquote(uri)), "rb") as f:
        return f.read()


def load_glb(path: str) -> Gltf:
    with open(path, "rb") as f:
        data = f.read()
    if path.lower().endswith(".gltf"):
        return Gltf(json.loads(data), b"", os.path.dirname(os.path.abspath(path)))
    magic, version, length = struct.unpack("<III", data[:12])
    if magic != GLB_MAGIC or version != 2:
        raise ValueError(f"{path}: not a glTF 2.0 binary")
    pos, js, bin_ = 12, None, b""
    while pos < length:
        clen, ctype = struct.unpack("<II", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + clen]
        if ctype == CHUNK_JSON:
            js = json.loads(body.decode("utf-8"))
        elif ctype == CHUNK_BIN and not bin_:
            bin_ = body
        pos += 8 + clen
    return Gltf(js, bin_, os.path.dirname(os.path.abspath(path)))


def local_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"], np.float64).reshape(4, 4).T  # column-major
    t = np.array(node.get("translation", [0, 0, 0]), np.float64)
    x, y, z, w = node.get("rotation", [0, 0, 0, 1])
    s = np.array(node.get("scale", [1, 1, 1]), np.float64)
    r = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    m = np.eye(4)
    m[:3, :3] = r * s[None, :]
    m[:3, 3] = t
    return m


# --------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------

def _wrap(i: np.ndarray, n: int, mode: int) -> np.ndarray:
    if mode == CLAMP_TO_EDGE:
        return np.clip(i, 0, n - 1)
    if mode == MIRRORED_REPEAT:
        p = np.mod(i, 2 * n)
        return np.where(p < n, p, 2 * n - 1 - p)
    return np.mod(i, n)


def bilinear(img: np.ndarray, uv, wrap_s=REPEAT, wrap_t=REPEAT) -> np.ndarray:
    """GL_LINEAR magnification sample of img (H, W, C) at glTF uv.

    u runs along columns, v along rows from the first row of the image
    (three.js/GLTFLoader upload with flipY = false, so v = 0 is row 0)."""
    h, w = img.shape[:2]
    x = float(uv[0]) * w - 0.5
    y = float(uv[1]) * h - 0.5
    x0, y0 = math.floor(x), math.floor(y)
    fx, fy = x - x0, y - y0
    xs = _wrap(np.array([x0, x0 + 1]), w, wrap_s)
    ys = _wrap(np.array([y0, y0 + 1]), h, wrap_t)
    top = img[ys[0], xs[0]] * (1 - fx) + img[ys[0], xs[1]] * fx
    bot = img[ys[1], xs[0]] * (1 - fx) + img[ys[1], xs[1]] * fx
    return top * (1 - fy) + bot * fy


# --------------------------------------------------------------------------
# surface queries
# --------------------------------------------------------------------------

@dataclass
class SurfaceHit:
    node: str
    primitive: int
    triangle: int
    barycentric: np.ndarray      # (3,)
    world_point: np.ndarray      # (3,) point projected onto the triangle
    world_normal: np.ndarray     # (3,) geometric normal (winding order)
    distance: float              # distance of the query point to the triangle plane
    attributes: dict             # name -> interpolated value (TEXCOORD_0, ...)
    material: int | None


def _triangles(gl: Gltf, prim: dict) -> np.ndarray:
    mode = prim.get("mode", 4)
    if mode != 4:
        raise NotImplementedError(f"primitive mode {mode} (only TRIANGLES)")
    n = gl.json["accessors"][prim["attributes"]["POSITION"]]["count"]
    if "indices" in prim:
        idx = gl.accessor(prim["indices"])[:, 0].astype(np.int64)
    else:
        idx = np.arange(n)
    return idx.reshape(-1, 3)


def world_triangles(gl: Gltf, node_name: str):
    """Yield (primitive index, primitive dict, tri indices (T,3), world
    positions (N,3)) for the mesh of the named node."""
    ni = gl.node_index(node_name)
    node = gl.json["nodes"][ni]
    if "mesh" not in node:
        raise KeyError(f"node {node_name!r} has no mesh")
    m = gl.world_matrix(ni)
    for pi, prim in enumerate(gl.json["meshes"][node["mesh"]]["primitives"]):
        pos = gl.accessor(prim["attributes"]["POSITION"])
        wpos = pos @ m[:3, :3].T + m[:3, 3]
        yield pi, prim, _triangles(gl, prim), wpos


def locate(gl: Gltf, node_name: str, point, max_distance: float = 1e-3) -> SurfaceHit:
    """Find the triangle of the named node that contains the world point (the
    point may lie up to max_distance off the surface) and interpolate the
    vertex attributes there."""
    p = np.asarray(point, np.float64)
    best = None
    for pi, prim, tris, wpos in world_triangles(gl, node_name):
        for ti, (a, b, c) in enumerate(tris):
            A, B, C = wpos[a], wpos[b], wpos[c]
            n = np.cross(B - A, C - A)
            area2 = np.linalg.norm(n)
            if area2 < 1e-20:
                continue
            n /= area2
            d = float(np.dot(p - A, n))
            q = p - d * n
            # barycentric of q
            v0, v1, v2 = B - A, C - A, q - A
            d00, d01, d11 = v0 @ v0, v0 @ v1, v1 @ v1
            d20, d21 = v2 @ v0, v2 @ v1
            den = d00 * d11 - d01 * d01
            wb = (d11 * d20 - d01 * d21) / den
            wc = (d00 * d21 - d01 * d20) / den
            wa = 1 - wb - wc
            tol = -1e-6
            if min(wa, wb, wc) < tol or abs(d) > max_distance:
                continue
            if best is None or abs(d) < abs(best[0]):
                best = (d, pi, prim, ti, (a, b, c), np.array([wa, wb, wc]), q, n)
    if best is None:
        raise ValueError(f"point {p.tolist()} is not on node {node_name!r} (within {max_distance})")
    d, pi, prim, ti, verts, bary, q, n = best
    attrs = {}
    for name, acc in prim["attributes"].items():
        if name == "POSITION" or name.startswith(("JOINTS_", "WEIGHTS_")):
            continue
        vals = gl.accessor(acc)[list(verts)]
        attrs[name] = bary @ vals
    return SurfaceHit(node_name, pi, ti, bary, q, n, abs(d), attrs, prim.get("material"))


def first_hit_distance(gl: Gltf, origin, direction, eps: float = 1e-6) -> float:
    """Distance along the ray to the nearest triangle of any mesh node (both
    faces), or inf: used to keep probe cameras in front of other geometry."""
    o = np.asarray(origin, np.float64)
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    best = np.inf
    for n in gl.json.get("nodes", []):
        if "mesh" not in n or "name" not in n:
            continue
        for _, _, tris, w in world_triangles(gl, n["name"]):
            a, b, c = w[tris[:, 0]], w[tris[:, 1]], w[tris[:, 2]]
            e1, e2 = b - a, c - a
            p = np.cross(d, e2)
            det = np.einsum("ij,ij->i", e1, p)
            ok = np.abs(det) > 1e-12
            inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
            s = o - a
            u = np.einsum("ij,ij->i", s, p) * inv
            q = np.cross(s, e1)
            v = (q @ d) * inv
            t = np.einsum("ij,ij->i", e2, q) * inv
            hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > eps)
            if hit.any():
                best = min(best, float(t[hit].min()))
    return best


def triangle_centroids(gl: Gltf, node_name: str):
    """[(world centroid, world normal, area)] of every triangle of the node,
    largest first: handy for choosing probe points on a real baked mesh."""
    out = []
    for _, _, tris, wpos in world_triangles(gl, node_name):
        for a, b, c in tris:
            n = np.cross(wpos[b] - wpos[a], wpos[c] - wpos[a])
            area = 0.5 * np.linalg.norm(n)
            if area > 0:
                out.append(((wpos[a] + wpos[b] + wpos[c]) / 3, n / (2 * area), area))
    out.sort(key=lambda t: -t[2])
    return out


def planar_faces(gl: Gltf, node_name: str, digits: int = 3):
    """[(world centre, world normal, area)] of the node's planar faces, largest
    first: triangles grouped by plane (normal and offset rounded to `digits`),
    the centre being the area-weighted centroid of the group, or, when that
    falls outside the group (an L-shaped face), the centroid of its largest
    triangle.  The centres of a Cornell box's walls and of its boxes' sides."""
    groups = {}
    for _, _, tris, wpos in world_triangles(gl, node_name):
        for a, b, c in tris:
            A, B, C = wpos[a], wpos[b], wpos[c]
            n = np.cross(B - A, C - A)
            area = 0.5 * np.linalg.norm(n)
            if area <= 0:
                continue
            n = n / (2 * area)
            key = (tuple(np.round(n, digits) + 0.0), round(float(n @ A), digits) + 0.0)
            g = groups.setdefault(key, {"area": 0.0, "moment": np.zeros(3), "normal": n, "tris": []})
            g["area"] += area
            g["moment"] += area * (A + B + C) / 3
            g["tris"].append((area, (A, B, C)))
    out = []
    for g in groups.values():
        centre = g["moment"] / g["area"]
        if not any(_inside(centre, tri) for _, tri in g["tris"]):
            A, B, C = max(g["tris"], key=lambda t: t[0])[1]
            centre = (A + B + C) / 3
        out.append((centre, g["normal"], g["area"]))
    out.sort(key=lambda t: -t[2])
    return out


def _inside(p, tri, eps=1e-6) -> bool:
    A, B, C = tri
    n = np.cross(B - A, C - A)
    if abs(np.dot(p - A, n)) > 1e-4 * np.linalg.norm(n):
        return False
    return all(np.dot(np.cross(Q - P, p - P), n) >= -eps for P, Q in ((A, B), (B, C), (C, A)))


def sealed(gl: Gltf, node_name: str, point, normal, max_distance: float = 1e-4) -> bool:
    """Whether another node's surface lies on the point facing it (a box's
    bottom on the floor): such a point is never seen from anywhere."""
    normal = np.asarray(normal, np.float64)
    for n in gl.json.get("nodes", []):
        if "mesh" not in n or n.get("name") in (None, node_name):
            continue
        try:
            hit = locate(gl, n["name"], point, max_distance)
        except ValueError:
            continue
        if float(np.dot(hit.world_normal, normal)) < -0.9:
            return True
    return False


# --------------------------------------------------------------------------
# the expected colour
# --------------------------------------------------------------------------

def lightmap_materials(gl: Gltf) -> list[int]:
    return [i for i, m in enumerate(gl.json.get("materials", []))
            if "MOZ_lightmap" in m.get("extensions", {})]


def expected_color(glb, node_name: str, point, max_distance: float = 1e-3) -> dict:
    """Linear RGB the viewer must show at a world point on the named node:
    base colour (factor x texture, linear) x V, V = srgb_to_linear(lightmap
    PNG) x intensity.  ``glb`` is a path or a :class:`Gltf`.  Returns a dict
    with 'rgb' and the intermediate values (for diagnostics / reports)."""
    gl = glb if isinstance(glb, Gltf) else load_glb(glb)
    hit = locate(gl, node_name, point, max_distance)
    if hit.material is None:
        raise ValueError(f"node {node_name!r} primitive {hit.primitive} has no material")
    mat = gl.json["materials"][hit.material]
    pbr = mat.get("pbrMetallicRoughness", {})
    base = np.array(pbr.get("baseColorFactor", [1, 1, 1, 1]), np.float64)
    base_tex = None
    if "baseColorTexture" in pbr:
        ti = pbr["baseColorTexture"]
        if "KHR_texture_transform" in ti.get("extensions", {}):
            raise NotImplementedError("KHR_texture_transform")
        uv = hit.attributes[f"TEXCOORD_{ti.get('texCoord', 0)}"]
        base_tex = gl.texture_sample(ti["index"], uv, srgb=True)
        base = base * base_tex
    if "COLOR_0" in hit.attributes:  # three.js multiplies vertex colours in
        col = hit.attributes["COLOR_0"]
        base[: len(col)] *= col
    ext = mat.get("extensions", {}).get("MOZ_lightmap")
    if ext is None:
        raise ValueError(f"material {hit.material} ({mat.get('name')}) has no MOZ_lightmap")
    lm_uv = hit.attributes[f"TEXCOORD_{ext.get('texCoord', 0)}"]
    if ext.get("extras", {}).get("encoding") == "RGBM":
        # The GPU filters the linear RGBA, then the shader multiplies RGB by A.
        rgba = gl.texture_sample(ext["index"], lm_uv, srgb=False)
        lm = rgba[:3] * rgba[3]
    else:
        lm = gl.texture_sample(ext["index"], lm_uv, srgb=True)[:3]
    intensity = float(ext.get("intensity", 1.0))
    v = lm * intensity
    return {
        "rgb": base[:3] * v,
        "base": base[:3],
        "base_texture": None if base_tex is None else base_tex[:3],
        "lightmap_linear": lm,
        "intensity": intensity,
        "V": v,
        "uv_lightmap": np.asarray(lm_uv),
        "uv_base": np.asarray(hit.attributes.get("TEXCOORD_0", [np.nan, np.nan])),
        "world_point": hit.world_point,
        "world_normal": hit.world_normal,
        "material": mat.get("name", hit.material),
        "double_sided": bool(mat.get("doubleSided", False)),
    }
