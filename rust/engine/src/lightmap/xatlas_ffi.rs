//! Raw bindings to the xatlas C++ library (the version vendored and compiled by the `xatlas-rs`
//! crate, whose own Rust bindings only link on Windows). The layouts mirror that version's
//! `xatlas.h`; the functions are C++ and are bound by their Itanium-mangled names.

#![allow(non_snake_case, dead_code)]

use std::os::raw::c_void;

// Link the crate so that its static library (libxatlas.a) is linked in.
use xatlas_rs as _;

#[repr(C)]
pub struct Chart {
    pub atlasIndex: u32,
    pub indexArray: *mut u32,
    pub indexCount: u32,
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct Vertex {
    /// Sub-atlas index, -1 when the vertex is in none.
    pub atlasIndex: i32,
    /// In texels of the atlas, not normalised.
    pub uv: [f32; 2],
    /// The input vertex this one was split from.
    pub xref: u32,
}

#[repr(C)]
pub struct Mesh {
    pub chartArray: *mut Chart,
    pub chartCount: u32,
    pub indexArray: *mut u32,
    pub indexCount: u32,
    pub vertexArray: *mut Vertex,
    pub vertexCount: u32,
}

#[repr(C)]
pub struct Atlas {
    pub width: u32,
    pub height: u32,
    pub atlasCount: u32,
    pub chartCount: u32,
    pub meshCount: u32,
    pub meshes: *mut Mesh,
    pub utilization: *mut f32,
    pub texelsPerUnit: f32,
}

pub const INDEX_FORMAT_UINT32: i32 = 1;

#[repr(C)]
pub struct MeshDecl {
    pub vertexCount: u32,
    pub vertexPositionData: *const c_void,
    pub vertexPositionStride: u32,
    pub vertexNormalData: *const c_void,
    pub vertexNormalStride: u32,
    pub vertexUvData: *const c_void,
    pub vertexUvStride: u32,
    pub indexCount: u32,
    pub indexData: *const c_void,
    pub indexOffset: i32,
    pub indexFormat: i32,
    pub faceIgnoreData: *const bool,
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct ChartOptions {
    pub maxChartArea: f32,
    pub maxBoundaryLength: f32,
    pub proxyFitMetricWeight: f32,
    pub roundnessMetricWeight: f32,
    pub straightnessMetricWeight: f32,
    pub normalSeamMetricWeight: f32,
    pub textureSeamMetricWeight: f32,
    pub maxThreshold: f32,
    pub growFaceCount: u32,
    pub maxIterations: u32,
}

impl Default for ChartOptions {
    /// The header's defaults.
    fn default() -> Self {
        Self {
            maxChartArea: 0.0,
            maxBoundaryLength: 0.0,
            proxyFitMetricWeight: 2.0,
            roundnessMetricWeight: 0.01,
            straightnessMetricWeight: 6.0,
            normalSeamMetricWeight: 4.0,
            textureSeamMetricWeight: 0.5,
            maxThreshold: 2.0,
            growFaceCount: 32,
            maxIterations: 1,
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct PackOptions {
    pub attempts: i32,
    pub texelsPerUnit: f32,
    pub resolution: u32,
    pub maxChartSize: u32,
    pub blockAlign: bool,
    pub conservative: bool,
    pub padding: u32,
}

type ParameterizeFunc = Option<unsafe extern "C" fn(*const f32, *mut f32, u32, *const u32, u32, bool)>;
type ProgressFunc = Option<unsafe extern "C" fn(i32, i32, *mut c_void)>;

extern "C" {
    #[link_name = "_ZN6xatlas6CreateEv"]
    pub fn Create() -> *mut Atlas;
    #[link_name = "_ZN6xatlas7DestroyEPNS_5AtlasE"]
    pub fn Destroy(atlas: *mut Atlas);
    /// Returns AddMeshError (0 = success).
    #[link_name = "_ZN6xatlas7AddMeshEPNS_5AtlasERKNS_8MeshDeclE"]
    pub fn AddMesh(atlas: *mut Atlas, decl: *const MeshDecl) -> i32;
    #[link_name = "_ZN6xatlas8GenerateEPNS_5AtlasENS_12ChartOptionsEPFvPKfPfjPKjjbENS_11PackOptionsEPFvNS_16ProgressCategory4EnumEiPvESD_"]
    pub fn Generate(atlas: *mut Atlas, chart: ChartOptions, param: ParameterizeFunc, pack: PackOptions, progress: ProgressFunc, user: *mut c_void);
    #[link_name = "_ZN6xatlas13ComputeChartsEPNS_5AtlasENS_12ChartOptionsEPFvNS_16ProgressCategory4EnumEiPvES5_"]
    pub fn ComputeCharts(atlas: *mut Atlas, chart: ChartOptions, progress: ProgressFunc, user: *mut c_void);
    #[link_name = "_ZN6xatlas18ParameterizeChartsEPNS_5AtlasEPFvPKfPfjPKjjbEPFvNS_16ProgressCategory4EnumEiPvESB_"]
    pub fn ParameterizeCharts(atlas: *mut Atlas, param: ParameterizeFunc, progress: ProgressFunc, user: *mut c_void);
    #[link_name = "_ZN6xatlas10PackChartsEPNS_5AtlasENS_11PackOptionsEPFvNS_16ProgressCategory4EnumEiPvES5_"]
    pub fn PackCharts(atlas: *mut Atlas, pack: PackOptions, progress: ProgressFunc, user: *mut c_void);
    /// `print` is C's variadic `int (*)(const char *, ...)`; null silences xatlas (its chatter
    /// and its failed assertions, which it only prints).
    #[link_name = "_ZN6xatlas8SetPrintEPFiPKczEb"]
    pub fn SetPrint(print: *const c_void, verbose: bool);
}
