"""Reads shader node trees into the engine's material model. No bpy import: the functions only
read attributes that bpy nodes have (bl_idname, inputs, links, default_value…), so the rules are
plain Python.

Understood exactly: a Principled BSDF reached from the active Material Output (through reroutes),
with plain values on its inputs, and an Image Texture on Base Color whose coordinates are the
default UV map or a UV Map node. Anything else is baked with a stated fallback and a warning that
names the material.
"""
from dataclasses import dataclass, field
from typing import Any, List, Optional, Tuple

PRINCIPLED = "ShaderNodeBsdfPrincipled"
DIFFUSE = "ShaderNodeBsdfDiffuse"
EMISSION = "ShaderNodeEmission"
BACKGROUND = "ShaderNodeBackground"
IMAGE = "ShaderNodeTexImage"
UV_MAP = "ShaderNodeUVMap"
TEX_COORD = "ShaderNodeTexCoord"
REROUTE = "NodeReroute"

#: Blender's look of a surface without material: grey, diffuse.
DEFAULT_COLOR = (0.8, 0.8, 0.8)

#: Principled inputs whose links are ignored, and whose plain values are taken.
_SCALAR_INPUTS = ("Metallic", "Roughness", "IOR", "Transmission Weight", "Specular IOR Level",
                  "Emission Strength")
#: Principled lobes the engine does not model: a weight above 0 is worth a warning.
_UNSUPPORTED_WEIGHTS = ("Subsurface Weight", "Coat Weight", "Sheen Weight")


@dataclass
class Surface:
    """A material as the engine takes it (see `photonbake.Scene.add_material`)."""
    name: str
    base_color: Tuple[float, float, float] = DEFAULT_COLOR
    #: The image of an Image Texture on Base Color (an opaque object: a bpy Image here).
    texture: Any = None
    #: The UV layer of that texture: '' = the mesh's render-active UV map.
    texture_uv: str = ""
    metallic: float = 0.0
    roughness: float = 0.5
    transmission: float = 0.0
    ior: float = 1.5
    emission: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    emission_strength: float = 0.0
    specular: float = 1.0
    warnings: List[str] = field(default_factory=list)

    def arguments(self) -> dict:
        """Keyword arguments of `Scene.add_material`, less the texture pixels."""
        return dict(name=self.name, base_color=tuple(self.base_color), metallic=self.metallic,
                    roughness=self.roughness, transmission=self.transmission, ior=self.ior,
                    emission=tuple(self.emission), emission_strength=self.emission_strength,
                    specular=self.specular)


def _rgb(v) -> Tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _kind(node) -> str:
    """A node's type as the UI names it ("Noise Texture"), for messages."""
    return getattr(node, "bl_label", "") or node.bl_idname


def _fmt(c) -> str:
    return "(" + ", ".join(f"{x:.3g}" for x in c) + ")"


def _source(socket) -> Optional[Any]:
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


def output_node(tree, targets=("CYCLES", "ALL")):
    """The active output node of a material or world tree (Cycles' choice, as the reference)."""
    if tree is None:
        return None
    getter = getattr(tree, "get_output_node", None)
    if getter is not None:
        for t in targets:
            try:
                n = getter(t)
            except (TypeError, RuntimeError, ValueError):
                n = None
            if n is not None:
                return n
    outputs = [n for n in tree.nodes if n.bl_idname in ("ShaderNodeOutputMaterial", "ShaderNodeOutputWorld")]
    active = [n for n in outputs if getattr(n, "is_active_output", False)]
    return (active or outputs or [None])[0]


def surface_shader(tree):
    """The shader node linked to the active output's Surface, or None."""
    out = output_node(tree)
    if out is None or "Surface" not in out.inputs:
        return None
    src = _source(out.inputs["Surface"])
    return None if src is None else src.node


def principled_of(tree):
    """The Principled BSDF the material's output uses, or None."""
    n = surface_shader(tree)
    return n if n is not None and n.bl_idname == PRINCIPLED else None


def _base_texture(socket, surface: Surface):
    """Base Color's link: an Image Texture (with its UV map) or a stated fallback."""
    src = _source(socket)
    node = src.node
    fallback = _rgb(socket.default_value)
    if node.bl_idname != IMAGE or src.identifier != "Color":
        surface.warnings.append(
            f"material '{surface.name}': Base Color comes from a {_kind(node)} node ('{node.name}'), which is not "
            f"understood; its plain value {_fmt(fallback)} is used")
        return None, ""
    image = node.image
    if image is None:
        surface.warnings.append(
            f"material '{surface.name}': the Image Texture '{node.name}' on Base Color has no image; "
            f"{_fmt(fallback)} is used")
        return None, ""
    uv = ""
    vec = node.inputs["Vector"] if "Vector" in node.inputs else None
    vsrc = _source(vec) if vec is not None else None
    if vsrc is not None:
        vnode = vsrc.node
        if vnode.bl_idname == UV_MAP:
            uv = vnode.uv_map or ""
        elif vnode.bl_idname == TEX_COORD and vsrc.identifier == "UV":
            uv = ""
        else:
            surface.warnings.append(
                f"material '{surface.name}': the coordinates of texture '{node.name}' come from a "
                f"{_kind(vnode)} node, which is not understood; the default UV map is used")
    return image, uv


def read_principled(node, surface: Surface) -> Surface:
    """Fills `surface` from a Principled BSDF node."""
    ins = node.inputs
    base = ins["Base Color"]
    surface.base_color = _rgb(base.default_value)
    if _source(base) is not None:
        surface.texture, surface.texture_uv = _base_texture(base, surface)
        if surface.texture is not None:
            surface.base_color = (1.0, 1.0, 1.0)
    for name in _SCALAR_INPUTS + ("Emission Color", "Alpha", "Normal") + _UNSUPPORTED_WEIGHTS:
        if name in ins and _source(ins[name]) is not None:
            src = _source(ins[name]).node
            if name == "Normal":
                surface.warnings.append(
                    f"material '{surface.name}': the normal map ({_kind(src)} '{src.name}') is not baked; "
                    "the mesh's normals are used")
            else:
                value = ins[name].default_value
                shown = _fmt(value) if name == "Emission Color" else f"{float(value):.3g}"
                surface.warnings.append(
                    f"material '{surface.name}': {name} comes from a {_kind(src)} node ('{src.name}'), which is "
                    f"not understood; its plain value {shown} is used")
    surface.metallic = float(ins["Metallic"].default_value)
    surface.roughness = float(ins["Roughness"].default_value)
    surface.transmission = float(ins["Transmission Weight"].default_value)
    surface.ior = float(ins["IOR"].default_value)
    surface.emission = _rgb(ins["Emission Color"].default_value)
    surface.emission_strength = float(ins["Emission Strength"].default_value)
    surface.specular = 2.0 * float(ins["Specular IOR Level"].default_value)
    if "Alpha" in ins and float(ins["Alpha"].default_value) < 1.0:
        surface.warnings.append(
            f"material '{surface.name}': Alpha {float(ins['Alpha'].default_value):.3g} is not baked; the surface is opaque")
    for name in _UNSUPPORTED_WEIGHTS:
        if name in ins and _source(ins[name]) is None and float(ins[name].default_value) > 0.0:
            surface.warnings.append(
                f"material '{surface.name}': {name} {float(ins[name].default_value):.3g} is not baked (no such lobe)")
    return surface


def read_material(mat, uses_nodes: bool = True) -> Surface:
    """The engine's view of a bpy Material (None: Blender's default surface)."""
    if mat is None:
        return Surface(name="(no material)", roughness=1.0, specular=0.0)
    s = Surface(name=mat.name)
    tree = mat.node_tree if uses_nodes else None
    if tree is None:
        s.base_color = _rgb(mat.diffuse_color)
        s.metallic = float(mat.metallic)
        s.roughness = float(mat.roughness)
        return s
    node = surface_shader(tree)
    if node is not None and node.bl_idname == PRINCIPLED:
        return read_principled(node, s)
    fallback = _rgb(mat.diffuse_color)
    if node is None:
        s.base_color = (0.0, 0.0, 0.0)
        s.specular = 0.0
        s.warnings.append(f"material '{mat.name}': nothing is linked to the output's Surface; baked as black")
    elif node.bl_idname == DIFFUSE:
        s.base_color, s.roughness, s.specular = _rgb(node.inputs["Color"].default_value), 1.0, 0.0
        linked = _source(node.inputs["Color"]) is not None
        s.warnings.append(
            f"material '{mat.name}': the surface is a Diffuse BSDF, not a Principled BSDF; baked as a diffuse "
            f"surface of colour {_fmt(s.base_color)}" + (" (its linked Color is not understood)" if linked else ""))
    elif node.bl_idname == EMISSION:
        s.base_color, s.specular = (0.0, 0.0, 0.0), 0.0
        s.emission = _rgb(node.inputs["Color"].default_value)
        s.emission_strength = float(node.inputs["Strength"].default_value)
        s.warnings.append(
            f"material '{mat.name}': the surface is an Emission shader, not a Principled BSDF; baked as a black "
            f"emitter of {_fmt(s.emission)} × {s.emission_strength:.3g}")
    else:
        s.base_color, s.roughness, s.specular = fallback, 1.0, 0.0
        s.warnings.append(
            f"material '{mat.name}': the surface is a {_kind(node)} ('{node.name}'), not a Principled BSDF; "
            f"baked as a diffuse surface of its viewport colour {_fmt(fallback)}")
    return s


def read_world(world, uses_nodes: bool = True) -> Tuple[Tuple[float, float, float], float, List[str]]:
    """`(color, strength, warnings)` of a world: its Background shader's Color × Strength, or
    world.color when it has no nodes. The engine's environment is uniform."""
    if world is None:
        return (0.0, 0.0, 0.0), 0.0, []
    tree = world.node_tree if uses_nodes else None
    if tree is None:
        return _rgb(world.color), 1.0, []
    warnings = []
    node = surface_shader(tree)
    if node is None:
        return (0.0, 0.0, 0.0), 0.0, []
    if node.bl_idname != BACKGROUND:
        warnings.append(
            f"world '{world.name}': the surface is a {_kind(node)}, not a Background shader; its viewport colour "
            f"{_fmt(world.color)} is used")
        return _rgb(world.color), 1.0, warnings
    color = node.inputs["Color"]
    strength = node.inputs["Strength"]
    c, st = _rgb(color.default_value), float(strength.default_value)
    for sock, shown in ((color, _fmt(c)), (strength, f"{st:.3g}")):
        src = _source(sock)
        if src is not None:
            warnings.append(
                f"world '{world.name}': Background {sock.name} comes from a {_kind(src.node)} node, but the "
                f"environment is uniform; its plain value {shown} is used")
    return c, st, warnings
