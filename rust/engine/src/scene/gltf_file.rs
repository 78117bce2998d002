//! Opening a glTF file (`.gltf` or `.glb`): the one reader that the importer and the exporter
//! share. The `gltf` crate splits the container, validates the document and loads the buffers
//! (the GLB's BIN chunk, data URIs, files beside a `.gltf`); the raw JSON is kept beside it for
//! the exporter's lossless edits. Hostile input is an error naming the file, never a panic.

use super::gltf_accessor;
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// A parsed glTF file and its loaded buffers.
pub struct GltfFile {
    pub document: gltf::Document,
    /// Buffer bytes by buffer index.
    pub buffers: Vec<gltf::buffer::Data>,
    /// The JSON exactly as written (every extension and extra kept), for edits.
    pub json: serde_json::Value,
    /// Where external buffers and images are resolved from.
    pub base: Option<PathBuf>,
    /// The file's name, for messages.
    pub source: String,
}

/// Parses `bytes`; `base` resolves a `.gltf`'s external buffers and images.
pub fn open(bytes: &[u8], base: Option<&Path>, source: &str) -> Result<GltfFile> {
    // The gltf crate validates the document; a panic inside it on hostile input becomes an
    // error, never a crash.
    let parsed = std::panic::catch_unwind(|| -> std::result::Result<_, String> {
        let unchecked = gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| format!("not a valid glTF file: {e}"))?;
        check_attribute_indices(unchecked.document.as_json())?;
        let document = gltf::Document::from_json(unchecked.document.into_json()).map_err(|e| format!("not a valid glTF file: {e}"))?;
        let buffers = gltf::import_buffers(&document, base, unchecked.blob).map_err(|e| format!("cannot load buffers: {e}"))?;
        Ok((document, buffers))
    });
    let (document, buffers) = match parsed {
        Ok(Ok(x)) => x,
        Ok(Err(m)) => return Err(Error::file(source, m)),
        Err(_) => return Err(Error::file(source, "malformed glTF (the parser failed)")),
    };
    let json_bytes: std::borrow::Cow<[u8]> = if bytes.starts_with(b"glTF") {
        gltf::Glb::from_slice(bytes).map_err(|e| Error::file(source, format!("not a valid GLB: {e}")))?.json
    } else {
        bytes.into()
    };
    let json = serde_json::from_slice(&json_bytes).map_err(|e| Error::file(source, format!("not glTF JSON: {e}")))?;
    Ok(GltfFile { document, buffers, json, base: base.map(Path::to_path_buf), source: source.to_string() })
}

/// The gltf crate's validator indexes the POSITION accessor before checking that it exists;
/// every attribute and index accessor reference is checked here first.
fn check_attribute_indices(root: &gltf::json::Root) -> std::result::Result<(), String> {
    let n = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let refs = prim.attributes.values().chain(prim.indices.as_ref());
            if let Some(bad) = refs.map(|i| i.value()).find(|&i| i >= n) {
                return Err(format!("mesh {m} primitive {p} refers to accessor {bad}, but the file has {n}"));
            }
        }
    }
    Ok(())
}

impl GltfFile {
    fn err(&self, msg: impl std::fmt::Display) -> Error {
        Error::file(&self.source, msg.to_string())
    }

    /// The bytes of a buffer, by index.
    pub fn buffer(&self, index: usize) -> Option<&[u8]> {
        self.buffers.get(index).map(|d| &d.0[..])
    }

    /// Every image decoded to pixels (the importer's textures).
    pub fn decoded_images(&self) -> std::result::Result<Vec<gltf::image::Data>, gltf::Error> {
        gltf::import_images(&self.document, self.base.as_deref(), &self.buffers)
    }

    /// One image decoded to pixels.
    pub fn decoded_image(&self, index: usize) -> Option<gltf::image::Data> {
        let image = self.document.images().nth(index)?;
        gltf::image::Data::from_source(image.source(), self.base.as_deref(), &self.buffers).ok()
    }

    /// An image's encoded bytes (PNG, JPEG…) as the file holds them (from a URI, padded to four
    /// bytes by the buffer loader; decoders ignore the trailing zeros), and its MIME type.
    pub fn encoded_image(&self, index: usize) -> Result<(Vec<u8>, String)> {
        let image = self.document.images().nth(index).ok_or_else(|| self.err(format!("image {index} missing")))?;
        match image.source() {
            gltf::image::Source::View { view, mime_type } => {
                let data = self.buffer(view.buffer().index()).and_then(|b| b.get(view.offset()..view.offset().checked_add(view.length())?));
                Ok((data.ok_or_else(|| self.err(format!("image {index}: its buffer view lies outside its buffer")))?.to_vec(), mime_type.to_string()))
            }
            gltf::image::Source::Uri { uri, mime_type } => {
                // The buffer loader reads data URIs and (percent-decoded) relative files alike.
                let data = gltf::buffer::Data::from_source(gltf::buffer::Source::Uri(uri), Some(self.base.as_deref().unwrap_or(Path::new("."))))
                    .map_err(|e| self.err(format!("image {index} ({uri}): {e}")))?;
                let mime = mime_type.map(str::to_string).unwrap_or_else(|| {
                    if uri.to_ascii_lowercase().ends_with(".png") || uri.starts_with("data:image/png") { "image/png" } else { "image/jpeg" }.to_string()
                });
                Ok((data.0, mime))
            }
        }
    }

    /// The raw bytes of every element of accessor `index`, bounds-checked (zeros when it has no
    /// buffer view). Sparse accessors are refused: their elements are not stored in place.
    pub fn raw_elements(&self, index: usize) -> Result<Vec<&[u8]>> {
        static ZEROS: [u8; 64] = [0; 64];
        let acc = self.document.accessors().nth(index).ok_or_else(|| self.err(format!("accessor {index} missing")))?;
        if acc.sparse().is_some() {
            return Err(self.err(format!("accessor {index} is sparse; re-indexing sparse accessors is not supported")));
        }
        gltf_accessor::check_bounds(&acc, &self.buffers, &format!("accessor {index}")).map_err(|m| self.err(m))?;
        let size = acc.size();
        let Some(view) = acc.view() else {
            return Ok(vec![&ZEROS[..size.min(ZEROS.len())]; acc.count()]);
        };
        let data = self.buffer(view.buffer().index()).ok_or_else(|| self.err(format!("accessor {index}: buffer missing")))?;
        let base = view.offset() + acc.offset();
        let stride = view.stride().unwrap_or(size);
        Ok((0..acc.count()).map(|i| &data[base + i * stride..base + i * stride + size]).collect())
    }
}
