//! Writing a bake: EXR lightmaps and caustic maps, `report.json` and `preview.png`, each to a
//! temporary name first and renamed into place, so that a killed bake never leaves a
//! half-written file. Object names become safe file names here.

pub mod exr_file;
pub mod gltf_export;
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
    let names = names::safe_names(result.maps.iter().map(|m| m.name.as_str()));
    for (m, safe) in result.maps.iter().zip(&names) {
        let n = m.resolution as usize;
        let path = dir.join(format!("{safe}.lightmap.exr"));
        if let Some(w) = exr_file::write_rgb(&path, n, n, &m.lightmap, exr_float)? {
            result.report.warnings.push(format!("object '{}': {w}", m.name));
        }
        written.push(path.clone());
        let mut caustics_file = None;
        if let Some(c) = &m.caustics {
            let cpath = dir.join(format!("{safe}.caustics.exr"));
            if let Some(w) = exr_file::write_rgb(&cpath, n, n, c, exr_float)? {
                result.report.warnings.push(format!("object '{}' caustics: {w}", m.name));
            }
            caustics_file = Some(cpath.file_name().unwrap().to_string_lossy().to_string());
            written.push(cpath);
        }
        if m.caustics.is_none() {
            // A caustic map left by an earlier bake of this object would no longer match.
            let stale = dir.join(format!("{safe}.caustics.exr"));
            if stale.exists() {
                std::fs::remove_file(&stale).map_err(|e| Error::io(&stale, e))?;
            }
        }
        if let Some(o) = result.report.objects.get_mut(&m.name) {
            o.file = Some(path.file_name().unwrap().to_string_lossy().to_string());
            o.caustics_file = caustics_file;
        }
    }
    let preview = dir.join("preview.png");
    preview::write_contact_sheet(&preview, &result.maps, &names)?;
    written.push(preview);
    let report = dir.join("report.json");
    let json = serde_json::to_string_pretty(&result.report).map_err(|e| Error::Scene(format!("report: {e}")))?;
    write_atomic(&report, |tmp| std::fs::write(tmp, json.as_bytes()).map_err(|e| Error::io(tmp, e)))?;
    written.push(report);
    Ok(written)
}
