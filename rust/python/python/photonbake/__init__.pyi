"""Type stubs of the photonbake binding."""
from typing import Union, Any, Callable, Optional, Sequence

import numpy as np
import numpy.typing as npt

__version__: str

class Cancelled(Exception):
    """The progress callback returned False: the bake stopped and produced nothing."""

ArrayLike = npt.ArrayLike
Vec3 = Sequence[float]

class Scene:
    """A scene to bake, built from plain arrays (world space, metres; Blender UV convention)."""
    def __init__(self) -> None: ...
    @property
    def mesh_count(self) -> int: ...
    def add_material(
        self,
        base_color: Vec3 = (0.8, 0.8, 0.8),
        base_color_texture: Optional[npt.NDArray[np.float32]] = None,
        metallic: float = 0.0,
        roughness: float = 1.0,
        transmission: float = 0.0,
        ior: float = 1.45,
        emission: Vec3 = (0.0, 0.0, 0.0),
        emission_strength: float = 0.0,
        name: Optional[str] = None,
        specular: Optional[float] = None,
    ) -> int:
        """Adds a material and returns its index. `base_color_texture` is (H, W, 3|4) linear
        RGB(A), row 0 at the top; `specular` is the dielectric specular weight (0 by default:
        Blender's Specular IOR Level × 2)."""
    def add_mesh(
        self,
        name: str,
        positions: ArrayLike,
        indices: ArrayLike,
        normals: Optional[ArrayLike] = None,
        uv: Optional[ArrayLike] = None,
        lightmap_uv: Optional[ArrayLike] = None,
        material_indices: Optional[ArrayLike] = None,
        resolution: Optional[int] = None,
        bake: bool = True,
        lightmap_scale: float = 1.0,
        polygons: Optional[ArrayLike] = None,
    ) -> None:
        """positions (N, 3) float, indices (M, 3) int, normals (N, 3), uv and lightmap_uv
        (N, 2), material_indices (M,). Without lightmap_uv the mesh is unwrapped by xatlas;
        polygons (M,) names each triangle's polygon, which the unwrap keeps in one chart.
        resolution: its map's side in texels (None: from the bake's texel_density × lightmap_scale
        and the mesh's area)."""
    def add_point_light(self, position: Vec3, power: float, color: Vec3 = (1.0, 1.0, 1.0), radius: float = 0.0, name: Optional[str] = None) -> None:
        """power in W (radiant intensity power/4π); radius > 0: soft shadows."""
    def add_spot_light(self, position: Vec3, direction: Vec3, power: float, spot_size: float, spot_blend: float = 0.15, color: Vec3 = (1.0, 1.0, 1.0), radius: float = 0.0, name: Optional[str] = None) -> None:
        """spot_size: full cone angle in radians; spot_blend in [0, 1] as in Blender."""
    def add_sun_light(self, direction: Vec3, strength: float, color: Vec3 = (1.0, 1.0, 1.0), angle: float = 0.0, name: Optional[str] = None) -> None:
        """direction: where the light travels; strength W/m²; angle: angular diameter, radians."""
    def add_area_light(self, matrix: ArrayLike, shape: str, size_x: float, size_y: float, power: float, color: Vec3 = (1.0, 1.0, 1.0), name: Optional[str] = None) -> None:
        """matrix: Blender matrix_world (4×4, emits along local −Z); shape SQUARE, RECTANGLE,
        DISK or ELLIPSE; sizes in local units (diameters for round shapes); power in W."""
    def set_world(self, color: Vec3, strength: float) -> None:
        """A uniform environment of radiance color × strength."""

class BakeResult:
    lightmaps: dict[str, npt.NDArray[np.float32]]
    """Per image (an object's own map, named after it, or an atlas page, atlas_<k>), (H, W, 3)
    float32, row 0 at the top, texel = E/π."""
    caustic_maps: dict[str, npt.NDArray[np.float32]]
    """Per image that caustics reach, like lightmaps; lightmap + caustic map = the whole."""
    lightmap_uvs: dict[str, npt.NDArray[np.float32]]
    """(M, 3, 2) per triangle corner, Blender convention, for objects whose lightmap UVs the
    bake made (xatlas) or moved (onto an atlas page); one row per triangle given to add_mesh,
    NaN for the degenerate ones the bake dropped."""
    image_of: dict[str, str]
    """Object name → its image's name in lightmaps (itself, or its atlas page)."""
    report: dict[str, Any]
    """The report.json content."""

def bake(
    scene: Scene,
    preset: str = "production",
    progress: Optional[Callable[[str, float], Optional[bool]]] = None,
    threads: Optional[int] = None,
    **overrides: Any,
) -> BakeResult:
    """Bakes the scene with a preset (draft, preview, production, ultra) and overrides
    (e.g. photons=2000000, max_dist=None for auto, indirect="final_gather"; typed values, or
    strings parsed as the CLI's --set parses them), applied together and then checked once.
    The GIL is released while baking; `progress(phase, fraction)` may
    return False to cancel (raises Cancelled). `memory_limit="4G"` (bytes, or a K/M/G/T size)
    refuses a bake whose estimated peak memory is larger with MemoryError, before it starts;
    `report["memory"]` holds the estimate and the measured peak. Invalid input raises
    ValueError naming the object."""

def presets() -> list[str]: ...
def fold_warnings(warnings: list[str]) -> list[str]:
    """The warnings with every group of more than three alike ones (same subject, same message
    but for its figures) folded into one line that quotes the first and names the others."""
def preset_settings(preset: str = "production") -> dict[str, Any]: ...
def parameters() -> list[dict[str, Any]]:
    """Every bake parameter: key, kind (count, number, metres_or_auto, bool, choice, bytes), valid
    (the range in words), min, max, min_open, soft_max, label, group, machine, unit, doc, choices
    and presets (its value per preset: int, float, None for auto, bool or str)."""
def write_exr(path: str, image: npt.NDArray[np.float32], float32: bool = False) -> Optional[str]:
    """Writes an (H, W, 3) image as an RGB EXR (row 0 at the top), half floats unless float32 or
    out of half range; through a temporary file and a rename. Returns a warning or None."""
def read_exr(path: str) -> npt.NDArray[np.float32]:
    """Reads an RGB(A) EXR as (H, W, 3) float32, row 0 at the top."""
def safe_names(names: Sequence[str]) -> list[str]:
    """File-safe, unique forms of object names (the names the CLI's output files use)."""
def gltf_add_lightmaps(input: str, output: str, lightmaps: dict[str, Union[npt.NDArray[np.float32], str]], mode: str = "lightmap", texcoords: Optional[dict[str, int]] = None, images: Optional[dict[str, npt.NDArray[np.float32]]] = None, keep_lights: bool = False) -> dict[str, Any]:
    """Adds lightmaps to a glTF (e.g. Blender's own export) as the CLI's --gltf does: per node
    named in `lightmaps` ((N, N, 3) lightmap + caustics, row 0 at the top) a MOZ_lightmap texture
    (mode "lightmap") or an unlit base colour of albedo × lightmap (mode "unlit"); `texcoords`
    gives per node the TEXCOORD_n of its lightmap UVs (default 1). With `images` (e.g. atlas
    pages), a node's entry may name one of them instead: nodes naming one image share its
    texture. The file's punctual lights are dropped (their light is in the lightmaps) unless
    keep_lights. Writes `output` (.glb) and returns the report: per texture its intensity and
    8-bit quantisation error, and lights_dropped."""
