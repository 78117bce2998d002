//! Writing a bake: EXR lightmaps and caustic maps, `report.json` and `preview.png`, each to a
//! temporary name first and renamed into place, so that a killed bake never leaves a
//! half-written file. Object names become safe file names here.

pub mod exr_file;
pub mod gltf_export;
pub mod lightmap_encoding;
pub mod names;
pub mod preview;

use crate::bake::BakeOutput;
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let r = write(&tmp);
    if let Err(e) = r {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// Writes every output of `result` into `dir` (created if missing) and records the file names
/// in the report. Returns the paths written.
pub fn write_outputs(dir: &Path, result: &mut BakeOutput, exr_float: bool) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut written = Vec::new();
    let names = names::safe_names(result.images.iter().map(|m| m.name.as_str()));
    let mut files: Vec<(Option<String>, Option<String>)> = Vec::with_capacity(names.len());
    for (m, safe) in result.images.iter().zip(&names) {
        let n = m.resolution as usize;
        let path = dir.join(format!("{safe}.lightmap.exr"));
        if let Some(w) = exr_file::write_rgb(&path, n, n, &m.lightmap, exr_float)? {
            result.report.add_warnings([format!("lightmap '{}': {w}", m.name)], false);
        }
        written.push(path.clone());
        let mut caustics_file = None;
        let cpath = dir.join(format!("{safe}.caustics.exr"));
        match &m.caustics {
            Some(c) => {
                if let Some(w) = exr_file::write_rgb(&cpath, n, n, c, exr_float)? {
                    result.report.add_warnings([format!("lightmap '{}' caustics: {w}", m.name)], false);
                }
                caustics_file = Some(file_name(&cpath));
                written.push(cpath);
            }
            // A caustic map left by an earlier bake of this image would no longer match.
            None if cpath.exists() => std::fs::remove_file(&cpath).map_err(|e| Error::io(&cpath, e))?,
            None => {}
        }
        files.push((Some(file_name(&path)), caustics_file));
    }
    for o in &result.objects {
        if let Some(r) = result.report.objects.get_mut(&o.name) {
            (r.file, r.caustics_file) = files[o.image].clone();
        }
    }
    if let Some(atlas) = &mut result.report.atlas {
        for (page, f) in atlas.pages.iter_mut().zip(&files) {
            (page.file, page.caustics_file) = f.clone();
        }
    }
    let preview = dir.join("preview.png");
    preview::write_contact_sheet(&preview, &result.images, &names)?;
    written.push(preview);
    let report = dir.join("report.json");
    let json = serde_json::to_string_pretty(&result.report).map_err(|e| Error::Scene(format!("report: {e}")))?;
    write_atomic(&report, |tmp| std::fs::write(tmp, json.as_bytes()).map_err(|e| Error::io(tmp, e)))?;
    written.push(report);
    Ok(written)
}

fn file_name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default()
}
