"""Reads shader node trees into the engine's material model. No bpy import: the functions only
read attributes that bpy nodes have (bl_idname, inputs, links, default_value…), so the rules are
plain Python.

Understood exactly: a Principled BSDF reached from the active Material Output (through reroutes),
whose Base Color, Alpha, Metallic and Roughness reduce (`node_values`) to constants or to a factor
times an image or one of its channels (the graphs Blender's glTF importer builds: Mix Multiply of
the image by the factor, Separate Color of the metallic-roughness image, the Math alpha cut-off).
Anything else is baked with a stated fallback and a warning that names the material.
"""
from dataclasses import dataclass, field
from typing import Any, List, Optional, Tuple

from . import node_values
from .node_values import Attribute, Cut, Texel, Unknown

PRINCIPLED = "ShaderNodeBsdfPrincipled"
DIFFUSE = "ShaderNodeBsdfDiffuse"
EMISSION = "ShaderNodeEmission"
BACKGROUND = "ShaderNodeBackground"
IMAGE = "ShaderNodeTexImage"
UV_MAP = "ShaderNodeUVMap"
NORMAL_MAP = "ShaderNodeNormalMap"
TEX_COORD = "ShaderNodeTexCoord"
REROUTE = "NodeReroute"

#: Blender's look of a surface without material: grey, diffuse.
DEFAULT_COLOR = (0.8, 0.8, 0.8)

#: Principled inputs whose links are ignored, and whose plain values are taken.
_SCALAR_INPUTS = ("IOR", "Transmission Weight", "Specular IOR Level", "Emission Strength")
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
    #: A colour attribute multiplying the base colour (and texture), per vertex: its name, ''
    #: for the mesh's render-active one; None when there is none.
    color_attribute: Optional[str] = None
    metallic: float = 0.0
    roughness: float = 0.5
    transmission: float = 0.0
    ior: float = 1.5
    emission: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    emission_strength: float = 0.0
    specular: float = 1.0
    #: Coverage: OPAQUE, MASK (cut away where alpha < alpha_cutoff) or BLEND (partial).
    alpha_mode: str = "OPAQUE"
    alpha: float = 1.0
    alpha_cutoff: float = 0.5
    #: `(image, channel)` whose channel (0–3, 3 = alpha) times `alpha` is the coverage.
    alpha_source: Optional[Tuple[Any, int]] = None
    #: `(image, channel)` whose channel times `metallic` / `roughness` is the input.
    metallic_source: Optional[Tuple[Any, int]] = None
    roughness_source: Optional[Tuple[Any, int]] = None
    #: The image of a tangent-space Normal Map node's Color on Normal, and its Strength.
    normal_map: Any = None
    normal_strength: float = 1.0
    warnings: List[str] = field(default_factory=list)

    def arguments(self) -> dict:
        """Keyword arguments of `Scene.add_material`, less the texture pixels."""
        return dict(name=self.name, base_color=tuple(self.base_color), metallic=self.metallic,
                    roughness=self.roughness, transmission=self.transmission, ior=self.ior,
                    emission=tuple(self.emission), emission_strength=self.emission_strength,
                    specular=self.specular, alpha=self.alpha, alpha_mode=self.alpha_mode,
                    alpha_cutoff=self.alpha_cutoff, normal_strength=self.normal_strength)

    def channel_sources(self) -> List[Tuple[str, Any, int]]:
        """`(keyword of Scene.add_material, image, channel)` of every image channel the material
        reads besides its base colour texture."""
        sources = (("alpha_texture", self.alpha_source), ("metallic_texture", self.metallic_source),
                   ("roughness_texture", self.roughness_source))
        return [(key, src[0], src[1]) for key, src in sources if src is not None]


def _rgb(v) -> Tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


_kind = node_values.kind
_source = node_values.source


def _fmt(c) -> str:
    return "(" + ", ".join(f"{x:.3g}" for x in c) + ")"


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


def _fallback(surface: Surface, name: str, why: str, shown: str) -> None:
    surface.warnings.append(
        f"material '{surface.name}': {name} comes from {why}, which is not understood; its plain value {shown} is used")


def _read_base_color(socket, surface: Surface) -> None:
    surface.base_color = _rgb(socket.default_value)
    v = node_values.evaluate(socket)
    if isinstance(v, tuple):
        surface.base_color = v
    elif isinstance(v, float):
        surface.base_color = (v, v, v)
    elif isinstance(v, Texel) and v.channel is None:
        surface.texture, surface.texture_uv, surface.base_color = v.image, v.uv, tuple(v.factor)
        surface.color_attribute = v.tint
    elif isinstance(v, Attribute):
        surface.base_color, surface.color_attribute = tuple(v.factor), v.name
    else:
        why = v.reason if isinstance(v, Unknown) else "one channel of a texture"
        _fallback(surface, "Base Color", why, _fmt(surface.base_color))


def _read_scalar(socket, surface: Surface, name: str) -> Tuple[float, Optional[Tuple[Any, int]]]:
    """`(value, (image, channel) or None)` of Metallic or Roughness."""
    plain = float(socket.default_value)
    v = node_values.evaluate(socket)
    if isinstance(v, float):
        return v, None
    if isinstance(v, Texel) and v.channel is not None:
        return float(v.factor), (v.image, v.channel)
    why = v.reason if isinstance(v, Unknown) else ("a colour texture" if isinstance(v, Texel) else
                                                   "a colour attribute" if isinstance(v, Attribute) else "a cut-out")
    _fallback(surface, name, why, f"{plain:.3g}")
    return plain, None


def _share_uv(surface: Surface, what: str, uv: str) -> None:
    """The engine samples a material's images with one UV map, the base colour's: `what`,
    read with `uv`, takes it (and says so where it differs), or sets it without a base colour
    texture."""
    if surface.texture is not None and uv != surface.texture_uv:
        surface.warnings.append(
            f"material '{surface.name}': {what} uses UV map '{uv or '(render)'}' and Base Color's "
            f"'{surface.texture_uv or '(render)'}'; both are read with Base Color's")
    elif surface.texture is None:
        surface.texture_uv = uv


def _read_alpha(socket, surface: Surface) -> None:
    plain = float(socket.default_value)
    v = node_values.evaluate(socket)
    if isinstance(v, tuple):
        v = node_values.scalar(v)
    if isinstance(v, float):
        if v < 1.0:
            surface.alpha_mode, surface.alpha = "BLEND", min(max(v, 0.0), 1.0)
        return
    if isinstance(v, (Cut, Texel)) and v.channel is not None and not getattr(v, "inverted", False):
        _share_uv(surface, "Alpha's texture", v.uv)
        surface.alpha_source = (v.image, v.channel)
        if isinstance(v, Cut):
            surface.alpha_mode, surface.alpha_cutoff = "MASK", min(max(v.cutoff, 0.0), 1.0)
        else:
            surface.alpha_mode, surface.alpha = "BLEND", min(max(float(v.factor), 0.0), 1.0)
        return
    why = v.reason if isinstance(v, Unknown) else ("an inverted cut-out" if isinstance(v, Cut) else
                                                   "a colour attribute" if isinstance(v, Attribute) else "a colour texture")
    surface.warnings.append(
        f"material '{surface.name}': Alpha comes from {why}, which is not understood; the surface is opaque"
        + (f" (its plain Alpha {plain:.3g} is not used)" if plain < 1.0 else ""))


def _read_normal(socket, surface: Surface) -> None:
    """Fills the normal map from a tangent-space Normal Map node whose Color is an image (the
    graph Blender's glTF importer builds); warns of anything else on Normal."""
    src = _source(socket)
    if src is None:
        return
    node, why = src.node, None
    if node.bl_idname != NORMAL_MAP:
        why = f"a {_kind(node)} node ('{node.name}')"
    elif getattr(node, "space", "TANGENT") != "TANGENT":
        why = f"a Normal Map node ('{node.name}') in {node.space.lower().replace('_', ' ')} space"
    elif _source(node.inputs["Strength"]) is not None:
        why = f"a Normal Map node ('{node.name}') whose Strength is linked"
    else:
        v = node_values.evaluate(node.inputs["Color"])
        if not (isinstance(v, Texel) and v.channel is None and v.tint is None
                and all(abs(f - 1.0) < 1e-6 for f in v.factor)):
            why = f"a Normal Map node ('{node.name}') whose Color is not one image"
        else:
            # The tangents come from the one UV map too.
            _share_uv(surface, "the normal map's image", v.uv)
            surface.normal_map = v.image
            surface.normal_strength = max(float(node.inputs["Strength"].default_value), 0.0)
            return
    surface.warnings.append(
        f"material '{surface.name}': Normal comes from {why}, which is not understood; the mesh's normals are used")


def read_principled(node, surface: Surface) -> Surface:
    """Fills `surface` from a Principled BSDF node."""
    ins = node.inputs
    _read_base_color(ins["Base Color"], surface)
    surface.metallic, surface.metallic_source = _read_scalar(ins["Metallic"], surface, "Metallic")
    surface.roughness, surface.roughness_source = _read_scalar(ins["Roughness"], surface, "Roughness")
    if "Alpha" in ins:
        _read_alpha(ins["Alpha"], surface)
    if "Normal" in ins:
        _read_normal(ins["Normal"], surface)
    for name in _SCALAR_INPUTS + ("Emission Color",) + _UNSUPPORTED_WEIGHTS:
        if name in ins and _source(ins[name]) is not None:
            src = _source(ins[name]).node
            value = ins[name].default_value
            shown = _fmt(value) if name == "Emission Color" else f"{float(value):.3g}"
            _fallback(surface, name, f"a {_kind(src)} node ('{src.name}')", shown)
    surface.transmission = float(ins["Transmission Weight"].default_value)
    surface.ior = float(ins["IOR"].default_value)
    surface.emission = _rgb(ins["Emission Color"].default_value)
    surface.emission_strength = float(ins["Emission Strength"].default_value)
    surface.specular = 2.0 * float(ins["Specular IOR Level"].default_value)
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


ENVIRONMENT = "ShaderNodeTexEnvironment"


def _environment_image(socket, world_name, warnings) -> Tuple[Any, Tuple[float, float, float]]:
    """`(image, factor)` when Background Color is an equirectangular Environment Texture (times
    a colour), else `(None, None)`, with a warning for what is not understood."""
    src = _source(socket)
    node = src.node
    factor = (1.0, 1.0, 1.0)
    if node.bl_idname == "ShaderNodeMix" and node.data_type == "RGBA" and node.blend_type == "MULTIPLY" \
            and float(node_values.evaluate(node_values.input_by_identifier(node, "Factor_Float"))) == 1.0:
        a, b = node_values.input_by_identifier(node, "A_Color"), node_values.input_by_identifier(node, "B_Color")
        if _source(b) is None and _source(a) is not None:
            factor, src = _rgb(b.default_value), _source(a)
            node = src.node
    if node.bl_idname != ENVIRONMENT or src.identifier != "Color":
        return None, None
    vec = node.inputs["Vector"] if "Vector" in node.inputs else None
    if node.image is None or node.projection != "EQUIRECTANGULAR" or (vec is not None and _source(vec) is not None):
        what = ("has no image" if node.image is None else
                f"uses the {node.projection.lower()} projection" if node.projection != "EQUIRECTANGULAR" else
                "has its own coordinates")
        warnings.append(f"world '{world_name}': the Environment Texture '{node.name}' {what}, which is not understood; "
                        f"the Background's plain colour {_fmt(_rgb(socket.default_value))} is used")
        return None, None
    return node.image, factor


def read_world(world, uses_nodes: bool = True) -> Tuple[Tuple[float, float, float], float, List[str], Any]:
    """`(color, strength, warnings, image)` of a world: its Background shader's Color × Strength,
    or world.color when it has no nodes. Where Color is an equirectangular Environment Texture
    (times a colour), `image` is its bpy Image and `color` the factor; else `image` is None."""
    if world is None:
        return (0.0, 0.0, 0.0), 0.0, [], None
    tree = world.node_tree if uses_nodes else None
    if tree is None:
        return _rgb(world.color), 1.0, [], None
    warnings = []
    node = surface_shader(tree)
    if node is None:
        return (0.0, 0.0, 0.0), 0.0, [], None
    if node.bl_idname != BACKGROUND:
        warnings.append(
            f"world '{world.name}': the surface is a {_kind(node)}, not a Background shader; its viewport colour "
            f"{_fmt(world.color)} is used")
        return _rgb(world.color), 1.0, warnings, None
    color = node.inputs["Color"]
    strength = node.inputs["Strength"]
    c, st = _rgb(color.default_value), float(strength.default_value)
    image = None
    if _source(color) is not None:
        image, factor = _environment_image(color, world.name, warnings)
        if image is not None:
            c = factor
        else:
            v = node_values.evaluate(color)
            if isinstance(v, tuple):
                c = v
            elif not warnings:
                warnings.append(
                    f"world '{world.name}': Background Color comes from a {_kind(_source(color).node)} node, which is "
                    f"not understood; its plain value {_fmt(c)} is used")
    if _source(strength) is not None:
        v = node_values.evaluate(strength)
        if isinstance(v, float):
            st = v
        else:
            warnings.append(
                f"world '{world.name}': Background Strength comes from a {_kind(_source(strength).node)} node, which "
                f"is not understood; its plain value {st:.3g} is used")
    return c, st, warnings, image
