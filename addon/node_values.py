"""What a shader socket evaluates to, in the terms the engine bakes. No bpy import: only node
attributes are read (bl_idname, inputs, outputs, links, default_value, operation…).

A socket's value is one of
- a constant: a float, or an (r, g, b) tuple;
- `Texel`: a constant factor times an image's colour or one of its channels (R, G, B, alpha),
  a colour optionally times a mesh colour attribute as well (glTF's `COLOR_0`);
- `Attribute`: a constant colour times a mesh colour attribute (a Color Attribute node);
- `Cut`: 1 where an image channel reaches a cut-off, else 0 (the alpha cut-out Blender's glTF
  importer builds: `1 − (alpha < c)`, or `alpha > c`, or `round(alpha)`);
- `Unknown`: a node (or a combination) the rules do not reduce, with a reason for the warning.

The rules cover the nodes Blender's glTF importer and ordinary artists put between an Image
Texture and a Principled BSDF: Mix (Multiply, Mix, Add; colour and float; and the legacy MixRGB),
Separate/Combine Color (RGB mode; and the legacy Separate/Combine RGB), Math (multiply, add,
subtract, greater/less than, round), Color Attribute, RGB and Value nodes, and reroutes.
"""
from dataclasses import dataclass
from typing import Any, Optional, Tuple, Union

IMAGE = "ShaderNodeTexImage"
UV_MAP = "ShaderNodeUVMap"
TEX_COORD = "ShaderNodeTexCoord"
REROUTE = "NodeReroute"
COLOR_ATTRIBUTE = "ShaderNodeVertexColor"

#: Channel indices of a `Texel`: None is the colour, 0–2 red–blue, 3 the alpha.
ALPHA = 3
CHANNEL_NAMES = ("red", "green", "blue", "alpha")


@dataclass(frozen=True)
class Texel:
    """`factor × image` (colour: `channel` None, factor an RGB tuple) or `factor × channel`; a
    colour times the colour attribute `tint` too, when it is set ('' = the render-active one)."""
    image: Any
    uv: str
    channel: Optional[int]
    factor: Union[float, Tuple[float, float, float]]
    tint: Optional[str] = None


@dataclass(frozen=True)
class Attribute:
    """`factor ×` the mesh's colour attribute `name` ('' = its render-active one), linear RGB."""
    name: str
    factor: Tuple[float, float, float] = (1.0, 1.0, 1.0)


@dataclass(frozen=True)
class Cut:
    """1 where `image`'s `channel` ≥ `cutoff` (> for a strict test; the same on a texture), else 0."""
    image: Any
    uv: str
    channel: int
    cutoff: float
    #: The result is 1 where the channel is *below* the cut-off (before a `1 − x`).
    inverted: bool = False


@dataclass(frozen=True)
class Unknown:
    reason: str


Value = Union[float, Tuple[float, float, float], Texel, Attribute, Cut, Unknown]

_MAX_DEPTH = 32


def kind(node) -> str:
    """A node's type as the UI names it ("Noise Texture"), for messages."""
    return getattr(node, "bl_label", "") or node.bl_idname


def source(socket) -> Optional[Any]:
    """The output socket feeding `socket`, through reroutes; None when unlinked or muted."""
    seen = 0
    while socket is not None and socket.is_linked and seen < 64:
        links = [l for l in socket.links if not getattr(l, "is_muted", False)]
        if not links:
            return None
        out = links[0].from_socket
        node = out.node
        if node.bl_idname == REROUTE:
            socket = node.inputs[0]
            seen += 1
            continue
        return out
    return None


def input_by_identifier(node, identifier):
    """A node's input by identifier ("A_Color"; names repeat across a Mix node's variants)."""
    for i in node.inputs:
        if i.identifier == identifier:
            return i
    raise KeyError(f"{node.bl_idname} has no input {identifier}")


def _plain(socket) -> Value:
    v = socket.default_value
    if hasattr(v, "__len__"):
        return (float(v[0]), float(v[1]), float(v[2]))
    return float(v)


def _is_const(v) -> bool:
    return isinstance(v, (float, tuple))


def _rgb(v) -> Tuple[float, float, float]:
    return v if isinstance(v, tuple) else (v, v, v)


def _mul(a, b) -> Tuple[float, float, float]:
    """The channel-wise product of two colours (a float is grey)."""
    a, b = _rgb(a), _rgb(b)
    return (a[0] * b[0], a[1] * b[1], a[2] * b[2])


def scalar(v) -> float:
    # A colour read as a float is its luminance (Rec. 709 weights): Cycles' implicit conversion.
    if isinstance(v, tuple):
        return 0.2126 * v[0] + 0.7152 * v[1] + 0.0722 * v[2]
    return v


def _scale(v: Value, k) -> Value:
    """`v × k` for a constant `k` (float or RGB)."""
    if _is_const(v):
        if isinstance(v, tuple) or isinstance(k, tuple):
            return _mul(v, k)
        return v * k
    if isinstance(v, Texel):
        if v.channel is None:
            return Texel(v.image, v.uv, None, _mul(v.factor, k), v.tint)
        if isinstance(k, tuple):
            if k[0] == k[1] == k[2]:
                k = k[0]
            else:
                return Unknown("a texture channel times a colour")
        return Texel(v.image, v.uv, v.channel, v.factor * k)
    if isinstance(v, Attribute):
        return Attribute(v.name, _mul(v.factor, k))
    if isinstance(v, Cut) and not isinstance(k, tuple) and k == 1.0:
        return v
    return Unknown("a cut-out scaled")


def _product(a: Value, b: Value) -> Optional[Value]:
    """`a × b` of an image's colour and a colour attribute (either order), else None."""
    if isinstance(a, Attribute):
        a, b = b, a
    if isinstance(a, Texel) and a.channel is None and a.tint is None and isinstance(b, Attribute):
        return Texel(a.image, a.uv, None, _mul(a.factor, b.factor), b.name)
    return None


def _uv_of_image(node) -> Tuple[str, Optional[str]]:
    """`(uv map name, problem)` of an Image Texture's coordinates ('' = the render UV map)."""
    vec = node.inputs["Vector"] if "Vector" in node.inputs else None
    src = source(vec) if vec is not None else None
    if src is None:
        return "", None
    if src.node.bl_idname == UV_MAP:
        return src.node.uv_map or "", None
    if src.node.bl_idname == TEX_COORD and src.identifier == "UV":
        return "", None
    return "", f"its coordinates come from a {kind(src.node)} node"


def evaluate(socket, depth: int = 0) -> Value:
    """The value reaching input `socket` (its plain value when unlinked)."""
    src = source(socket)
    if src is None:
        return _plain(socket)
    if depth > _MAX_DEPTH:
        return Unknown("the node chain is too deep")
    return _output(src, depth + 1)


def _output(out, depth) -> Value:
    node = out.node
    t = node.bl_idname
    if getattr(node, "mute", False):
        return Unknown(f"the {kind(node)} node '{node.name}' is muted")
    if t == IMAGE:
        if node.image is None:
            return Unknown(f"the Image Texture '{node.name}' has no image")
        uv, problem = _uv_of_image(node)
        if problem:
            return Unknown(f"the Image Texture '{node.name}': {problem}")
        if out.identifier == "Alpha":
            return Texel(node.image, uv, ALPHA, 1.0)
        return Texel(node.image, uv, None, (1.0, 1.0, 1.0))
    if t in ("ShaderNodeRGB", "ShaderNodeValue"):
        return _plain(node.outputs[0])
    if t == COLOR_ATTRIBUTE:
        if out.identifier != "Color":
            return Unknown(f"the Color Attribute '{node.name}''s alpha")
        return Attribute(getattr(node, "layer_name", "") or "")
    if t in ("ShaderNodeMix", "ShaderNodeMixRGB"):
        return _mix(node, depth)
    if t in ("ShaderNodeSeparateColor", "ShaderNodeSeparateRGB"):
        if getattr(node, "mode", "RGB") != "RGB":
            return Unknown(f"the Separate Color '{node.name}' is in {node.mode} mode")
        k = {"Red": 0, "R": 0, "Green": 1, "G": 1, "Blue": 2, "B": 2}.get(out.identifier, out.identifier)
        v = evaluate(node.inputs[0], depth)
        if _is_const(v):
            return _rgb(v)[k]
        if isinstance(v, Texel) and v.channel is None and v.tint is None:
            return Texel(v.image, v.uv, k, _rgb(v.factor)[k])
        if isinstance(v, (Texel, Attribute)):
            return Unknown(f"Separate Color '{node.name}' of a colour attribute")
        return v if isinstance(v, Unknown) else Unknown(f"Separate Color '{node.name}' of a single channel")
    if t in ("ShaderNodeCombineColor", "ShaderNodeCombineRGB"):
        if getattr(node, "mode", "RGB") != "RGB":
            return Unknown(f"the Combine Color '{node.name}' is in {node.mode} mode")
        parts = [evaluate(i, depth) for i in node.inputs[:3]]
        if all(_is_const(p) for p in parts):
            return tuple(scalar(p) for p in parts)
        return next((p for p in parts if isinstance(p, Unknown)), Unknown(f"Combine Color '{node.name}' of textures"))
    if t == "ShaderNodeMath":
        return _math(node, depth)
    return Unknown(f"a {kind(node)} node ('{node.name}')")


def _mix(node, depth) -> Value:
    if node.bl_idname == "ShaderNodeMixRGB":
        fac_in, a_in, b_in, colour = node.inputs["Fac"], node.inputs["Color1"], node.inputs["Color2"], True
        clamp = getattr(node, "use_clamp", False)
    else:
        dt = node.data_type
        if dt not in ("RGBA", "FLOAT"):
            return Unknown(f"the Mix '{node.name}' mixes {dt.lower()}s")
        colour = dt == "RGBA"
        suffix = "Color" if colour else "Float"
        fac_in = input_by_identifier(node, "Factor_Float")
        a_in, b_in = input_by_identifier(node, "A_" + suffix), input_by_identifier(node, "B_" + suffix)
        clamp = getattr(node, "clamp_result", False)
    blend = getattr(node, "blend_type", "MIX") if colour else "MIX"
    f = evaluate(fac_in, depth)
    if not _is_const(f):
        return f if isinstance(f, Unknown) else Unknown(f"the Mix '{node.name}' has a textured factor")
    f = min(max(scalar(f), 0.0), 1.0)
    a, b = evaluate(a_in, depth), evaluate(b_in, depth)
    for v in (a, b):
        if isinstance(v, Unknown):
            return v
    if blend == "MIX":
        if f == 0.0:
            return a
        if f == 1.0:
            return b
        if _is_const(a) and _is_const(b):
            return _lerp(a, b, f, colour)
        return Unknown(f"the Mix '{node.name}' blends a texture part-way")
    if blend == "MULTIPLY":
        # A·(1 − f + f·B): one side must be constant.
        if _is_const(b):
            k = _lerp(1.0 if not colour else (1.0, 1.0, 1.0), b, f, colour)
            return _clamped(_scale(a, k), clamp)
        if _is_const(a) and f == 1.0:
            return _clamped(_scale(b, a), clamp)
        product = _product(a, b) if f == 1.0 and not clamp else None
        if product is not None:
            return product
        return Unknown(f"the Mix '{node.name}' multiplies two textures")
    if blend == "ADD":
        if _is_const(a) and _is_const(b):
            bb = _scale(b, f)
            return _clamped(tuple(x + y for x, y in zip(_rgb(a), _rgb(bb))) if colour else a + bb, clamp)
        if _is_const(b) and max(_rgb(b)) == 0.0 or f == 0.0:
            return a
        return Unknown(f"the Mix '{node.name}' adds to a texture")
    return Unknown(f"the Mix '{node.name}' blends by {blend.lower()}")


def _lerp(a, b, f, colour):
    if colour:
        a, b = _rgb(a), _rgb(b)
        return tuple(x + (y - x) * f for x, y in zip(a, b))
    return scalar(a) + (scalar(b) - scalar(a)) * f


def _clamped(v, clamp: bool):
    if not clamp:
        return v
    if isinstance(v, tuple):
        return tuple(min(max(x, 0.0), 1.0) for x in v)
    if isinstance(v, float):
        return min(max(v, 0.0), 1.0)
    return v


def _math(node, depth) -> Value:
    op = node.operation
    ins = [i for i in node.inputs if getattr(i, "enabled", True)]
    vals = [evaluate(i, depth) for i in ins[:2]]
    for v in vals:
        if isinstance(v, Unknown):
            return v
    vals = [scalar(v) if _is_const(v) else v for v in vals]
    a = vals[0]
    b = vals[1] if len(vals) > 1 else 0.0
    clamp = getattr(node, "use_clamp", False)
    if all(isinstance(v, float) for v in vals):
        table = {
            "ADD": lambda: a + b, "SUBTRACT": lambda: a - b, "MULTIPLY": lambda: a * b,
            "GREATER_THAN": lambda: float(a > b), "LESS_THAN": lambda: float(a < b),
            "ROUND": lambda: float(int(a + 0.5)) if a >= 0 else -float(int(-a + 0.5)),
            "MINIMUM": lambda: min(a, b), "MAXIMUM": lambda: max(a, b),
        }
        if op in table:
            return _clamped(table[op](), clamp)
        return Unknown(f"the Math '{node.name}' ({op.lower()}) on plain values")
    if op == "MULTIPLY":
        if isinstance(a, float):
            a, b = b, a
        if isinstance(b, float):
            return _clamped(_scale(a, b), clamp) if not clamp or isinstance(a, Cut) else Unknown("a clamped product")
    if isinstance(a, Texel) and a.channel is not None and isinstance(b, float) and a.factor > 0:
        # A channel against a constant: a cut-out at the constant, in the channel's own units.
        if op == "GREATER_THAN":
            return Cut(a.image, a.uv, a.channel, b / a.factor)
        if op == "LESS_THAN":
            return Cut(a.image, a.uv, a.channel, b / a.factor, inverted=True)
    if op == "ROUND" and isinstance(a, Texel) and a.channel is not None and a.factor > 0:
        return Cut(a.image, a.uv, a.channel, 0.5 / a.factor)
    if op == "SUBTRACT" and a == 1.0 and isinstance(b, Cut):
        return Cut(b.image, b.uv, b.channel, b.cutoff, inverted=not b.inverted)
    if op == "ADD" and isinstance(b, float) and b == 0.0:
        return a
    return Unknown(f"the Math '{node.name}' ({op.lower()}) of a texture")
