//! `photonbake trade`: the thesis' parameter tables (4–9, and 10) redone with an error column:
//! every row is a bake of the same scene, timed, and scored against a Cycles reference with
//! compare.py's metric. One parameter is swept at a time around the production preset; each
//! preset and the thesis' own parameter set get a row; optionally Cycles itself, baked through
//! bpy at a few sample counts on this machine, is drawn as the curve to beat.

use crate::plot::{self, Series};
use photonbake::compare::Reference;
use photonbake::progress::Progress;
use photonbake::scene::gltf_import;
use photonbake::{BakeSettings, Error};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One measured configuration.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    pub sweep: String,
    pub label: String,
    /// Overrides applied to the production preset (`key=value;…`), or `preset=NAME`.
    pub settings: String,
    pub seconds: f64,
    pub net: f64,
    pub rel_rmse: f64,
    pub bias: f64,
    pub records: usize,
    pub texels: usize,
    pub gather_rays: u64,
}

/// The rows to measure: `(sweep, label, settings string)`.
pub fn plan(quick: bool, outdoor: bool) -> Vec<(String, String, String)> {
    let mut rows: Vec<(String, String, String)> = Vec::new();
    let mut add = |sweep: &str, label: String, s: String| rows.push((sweep.to_string(), label, s));
    for p in ["draft", "preview", "production", "ultra"] {
        add("preset", p.to_string(), format!("preset={p}"));
        if quick && p == "preview" {
            break;
        }
    }
    if quick {
        add("max_cache_error", "0.5".into(), "max_cache_error=0.5".into());
        return rows;
    }
    for v in ["250000", "500000", "1000000", "5000000"] {
        add("photons", v.into(), format!("photons={v}"));
    }
    for v in ["1.0", "0.5", "0.3", "0.1"] {
        add("max_dist", v.into(), format!("max_dist={v}"));
    }
    for v in ["50", "200", "1000", "5000"] {
        add("num_nearest", v.into(), format!("num_nearest={v}"));
    }
    for v in ["0.6", "0.5", "0.2", "0.1", "0.05"] {
        add("max_cache_error", v.into(), format!("max_cache_error={v}"));
    }
    for v in ["0.6", "0.35", "0.2", "0.1", "0.05"] {
        add("max_cache_error, no in-front test", v.into(), format!("max_cache_error={v};in_front_test=false"));
    }
    for v in ["0.1", "0.02", "0.001", "0.0005"] {
        add("gather_eps", v.into(), format!("gather_eps={v}"));
    }
    add("cache_gradients", "off".into(), "cache_gradients=false".into());
    add("sample_emitters", "off (left to the gather)".into(), "sample_emitters=false".into());
    // Gathering at every texel, to compare with the cache at equal error.
    for (rays, max) in [("50", "100"), ("100", "400"), ("200", "800"), ("200", "3200")] {
        add("no cache (gather every texel)", format!("{rays} rays/batch, ≤{max}"), format!("irradiance_cache=false;gather_rays={rays};max_gather_rays={max}"));
    }
    // Tighter gathers, so that one of them reaches production's error.
    for (rays, max, eps) in [("400", "6400", "0.002"), ("800", "12800", "0.001")] {
        add(
            "no cache (gather every texel)",
            format!("{rays} rays/batch, ≤{max}, gather_eps {eps}"),
            format!("irradiance_cache=false;gather_rays={rays};max_gather_rays={max};gather_eps={eps}"),
        );
    }
    let a = if outdoor { "0.01" } else { "0.1" };
    add(
        "thesis",
        format!("thesis values (a = {a})"),
        format!("photons=5000000;max_dist=0.3;num_nearest=5000;caustic_photons=10000000;caustic_max_dist=0.08;caustic_num_nearest=5000;max_cache_error={a};gather_eps=0.0005;max_depth=20"),
    );
    rows
}

pub fn settings_of(spec: &str) -> Result<BakeSettings, Error> {
    let mut s = BakeSettings::preset("production")?;
    s.apply_pairs(spec.split(';').filter(|p| !p.is_empty()))?;
    Ok(s)
}

pub struct TradeArgs {
    pub scene: PathBuf,
    pub reference: PathBuf,
    pub out: PathBuf,
    pub resolution: u32,
    pub quick: bool,
    pub cycles_blend: Option<PathBuf>,
    pub cycles_samples: Vec<u32>,
    pub quiet: bool,
    /// Only the sweeps whose names start with one of these (all when empty).
    pub only: Vec<String>,
}

fn csv_field(s: &str) -> String {
    if s.contains(',') || s.contains('"') {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Reads a trade CSV written by [`run`].
pub fn read_csv(path: &Path) -> Result<Vec<Row>, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
    parse_csv(&text).map_err(|m| Error::file(path, m))
}

pub fn parse_csv(text: &str) -> Result<Vec<Row>, String> {
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        // Split on commas outside quotes.
        let mut fields = Vec::new();
        let (mut cur, mut q) = (String::new(), false);
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            match c {
                '"' if q && chars.peek() == Some(&'"') => {
                    cur.push('"');
                    chars.next();
                }
                '"' => q = !q,
                ',' if !q => fields.push(std::mem::take(&mut cur)),
                _ => cur.push(c),
            }
        }
        fields.push(cur);
        if fields.len() < 10 {
            return Err(format!("line {}: expected 10 fields, got {}", i + 1, fields.len()));
        }
        let num = |k: usize| fields[k].parse::<f64>().map_err(|_| format!("line {}: field {k} is not a number", i + 1));
        rows.push(Row {
            sweep: fields[0].clone(),
            label: fields[1].clone(),
            settings: fields[2].clone(),
            seconds: num(3)?,
            net: num(4)?,
            rel_rmse: num(5)?,
            bias: num(6)?,
            records: num(7)? as usize,
            texels: num(8)? as usize,
            gather_rays: num(9)? as u64,
        });
    }
    Ok(rows)
}

/// The cheapest measured engine configuration whose error is at most `target`, or the most
/// accurate one when none is.
pub fn pick(rows: &[Row], target: f64) -> Option<(&Row, bool)> {
    let engine: Vec<&Row> = rows.iter().filter(|r| r.sweep != "cycles" && r.net.is_finite()).collect();
    let ok = engine.iter().filter(|r| r.net <= target).min_by(|a, b| a.seconds.total_cmp(&b.seconds));
    match ok {
        Some(r) => Some((r, true)),
        None => engine.into_iter().min_by(|a, b| a.net.total_cmp(&b.net)).map(|r| (r, false)),
    }
}

pub fn run(a: &TradeArgs) -> Result<Vec<Row>, Error> {
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let reference = Reference::load(&a.reference)?;
    let (scene0, _) = gltf_import::load(&a.scene)?;
    let outdoor = scene0.world.is_some() || scene0.lights.iter().any(|l| matches!(l.kind, photonbake::scene::LightKind::Sun { .. }));
    let mut rows = Vec::new();
    let plan: Vec<_> = plan(a.quick, outdoor)
        .into_iter()
        .filter(|(sweep, _, _)| a.only.is_empty() || a.only.iter().any(|o| sweep.starts_with(o.as_str())))
        .collect();
    for (i, (sweep, label, spec)) in plan.iter().enumerate() {
        let settings = settings_of(spec)?;
        let mut scene = scene0.clone();
        for m in &mut scene.meshes {
            m.resolution = a.resolution;
        }
        let t = Instant::now();
        let out = photonbake::bake(&mut scene, &settings, &Progress::none())?;
        let seconds = t.elapsed().as_secs_f64();
        let score = reference.score_bake(&out.images);
        let row = Row {
            sweep: sweep.clone(),
            label: label.clone(),
            settings: spec.clone(),
            seconds,
            net: score.net,
            rel_rmse: score.rel_rmse,
            bias: score.bias,
            records: out.report.irradiance_cache.records,
            texels: out.report.texels,
            gather_rays: out.report.irradiance_cache.gather_rays,
        };
        if !a.quiet {
            eprintln!("[{}/{}] {sweep} = {label}: {:.2} s, net {:.2} %", i + 1, plan.len(), seconds, 100.0 * score.net);
        }
        rows.push(row);
    }
    // Cycles through bpy (make_scenes.py reference), on this machine.
    if let Some(blend) = &a.cycles_blend {
        let script = a.reference.parent().map(|p| p.join("../make_scenes.py")).filter(|p| p.exists()).unwrap_or_else(|| PathBuf::from("../shared/reference/make_scenes.py"));
        for &spp in &a.cycles_samples {
            let dir = a.out.join(format!("cycles_{spp}"));
            let t = Instant::now();
            let status = std::process::Command::new("python3")
                .arg(&script)
                .args(["reference"])
                .arg(blend)
                .arg(&dir)
                .args(["--samples", &spp.to_string(), "--res", &a.resolution.to_string(), "--seed", "7"])
                .stdout(std::process::Stdio::null())
                .status()
                .map_err(|e| Error::Scene(format!("cannot run {}: {e}", script.display())))?;
            if !status.success() {
                return Err(Error::Scene(format!("Cycles bake at {spp} spp failed ({status})")));
            }
            let wall = t.elapsed().as_secs_f64();
            let meta: serde_json::Value = std::fs::read_to_string(dir.join("meta.json")).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default();
            let bake_seconds = meta["objects"].as_object().map(|o| o.values().filter_map(|v| v["seconds"].as_f64()).sum::<f64>()).unwrap_or(wall);
            let cyc = Reference::load(&dir)?;
            let score = reference.score(|name| {
                let o = cyc.objects.iter().find(|o| o.name == name)?;
                Some((o.width, o.texels.iter().map(|t| t.unwrap_or(glam::Vec3::ZERO)).collect()))
            });
            if !a.quiet {
                eprintln!("cycles {spp} spp: {bake_seconds:.1} s baking ({wall:.1} s with start-up), net {:.2} %", 100.0 * score.net);
            }
            rows.push(Row {
                sweep: "cycles".into(),
                label: format!("{spp} spp"),
                settings: format!("samples={spp}"),
                seconds: bake_seconds,
                net: score.net,
                rel_rmse: score.rel_rmse,
                bias: score.bias,
                records: 0,
                texels: 0,
                gather_rays: 0,
            });
        }
    }
    write_outputs(a, &rows)?;
    Ok(rows)
}

fn write_outputs(a: &TradeArgs, rows: &[Row]) -> Result<(), Error> {
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let mut csv = String::from("sweep,label,settings,seconds,net,rel_rmse,bias,records,texels,gather_rays\n");
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{},{},{:.3},{:.5},{:.5},{:.5},{},{},{}",
            csv_field(&r.sweep),
            csv_field(&r.label),
            csv_field(&r.settings),
            r.seconds,
            r.net,
            r.rel_rmse,
            r.bias,
            r.records,
            r.texels,
            r.gather_rays
        );
    }
    let path = a.out.join("trade.csv");
    photonbake::output::write_atomic(&path, |tmp| std::fs::write(tmp, csv.as_bytes()).map_err(|e| Error::io(tmp, e)))?;
    let scene_name = a.scene.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    let mut md = format!(
        "Speed/accuracy trade on `{scene_name}` at {r}×{r}: each row one bake, timed on this machine; error = compare.py's `net` relative RMSE against the Cycles reference. Rows change one parameter of `production`.\n\n",
        r = a.resolution
    );
    md.push_str("| sweep | value | seconds | error (net) | bias | cache records | records / texels | gather rays |\n|---|---|---:|---:|---:|---:|---:|---:|\n");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {:.2} % | {:+.2} % | {} | {} | {} |",
            r.sweep,
            r.label,
            r.seconds,
            100.0 * r.net,
            100.0 * r.bias,
            if r.sweep == "cycles" { "–".into() } else { r.records.to_string() },
            if r.texels > 0 { format!("{:.1} %", 100.0 * r.records as f64 / r.texels as f64) } else { "–".into() },
            if r.sweep == "cycles" { "–".into() } else { r.gather_rays.to_string() },
        );
    }
    md.push_str(&equal_error_summary(rows));
    let path = a.out.join("trade.md");
    photonbake::output::write_atomic(&path, |tmp| std::fs::write(tmp, md.as_bytes()).map_err(|e| Error::io(tmp, e)))?;
    // Plot: one series per sweep, Cycles as a line with its 1/√t extrapolation.
    let palette: [[u8; 3]; 12] = [
        [31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75],
        [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207], [0, 0, 0], [90, 60, 160],
    ];
    let mut sweeps: Vec<String> = Vec::new();
    for r in rows {
        if !sweeps.contains(&r.sweep) {
            sweeps.push(r.sweep.clone());
        }
    }
    let mut series: Vec<Series> = Vec::new();
    for (k, s) in sweeps.iter().enumerate() {
        let pts: Vec<(f64, f64)> = rows.iter().filter(|r| &r.sweep == s).map(|r| (r.seconds, r.net)).collect();
        series.push(Series { name: s.chars().take(34).collect(), color: palette[k % palette.len()], points: pts, line: s == "cycles" || s == "preset" });
    }
    let cycles: Vec<&Row> = rows.iter().filter(|r| r.sweep == "cycles" && r.net > 0.0).collect();
    if !cycles.is_empty() {
        // Cycles' error falls as 1/√time: fit c = error·√t over its runs.
        let c = cycles.iter().map(|r| r.net * r.seconds.sqrt()).sum::<f64>() / cycles.len() as f64;
        let (lo, hi) = rows.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| (a.min(r.seconds), b.max(r.seconds)));
        let pts: Vec<(f64, f64)> = (0..=40).map(|i| lo * (hi * 100.0 / lo).powf(i as f64 / 40.0)).map(|t| (t, c / t.sqrt())).collect();
        series.push(Series { name: "Cycles fit: error ~ 1/sqrt(t)".into(), color: [120, 120, 120], points: pts, line: true });
    }
    plot::write(&a.out.join("trade.png"), &format!("photonbake speed/accuracy on {scene_name}"), &series).map_err(Error::Scene)?;
    Ok(())
}

/// The comparisons at equal error that the trade is for: the cache against gathering at every
/// texel, production against Cycles (whose error falls as 1/√t), draft against production.
fn equal_error_summary(rows: &[Row]) -> String {
    let find = |sweep: &str, label: &str| rows.iter().find(|r| r.sweep == sweep && r.label == label && r.net.is_finite());
    let Some(prod) = find("preset", "production") else {
        return String::new();
    };
    let mut out = format!("\n**At equal error** (production: {:.2} % in {:.2} s):\n\n", 100.0 * prod.net, prod.seconds);
    let no_cache: Vec<&Row> = rows.iter().filter(|r| r.sweep.starts_with("no cache") && r.net.is_finite()).collect();
    match no_cache.iter().filter(|r| r.net <= prod.net).min_by(|a, b| a.seconds.total_cmp(&b.seconds)) {
        Some(r) => {
            let _ = writeln!(out, "- gathering at every texel reaches it at {} ({:.2} %) in {:.2} s: the cache is {:.1}× faster;", r.label, 100.0 * r.net, r.seconds, r.seconds / prod.seconds);
        }
        None => {
            if let Some(r) = no_cache.iter().min_by(|a, b| a.net.total_cmp(&b.net)) {
                let _ = writeln!(
                    out,
                    "- gathering at every texel never reaches it here: its best, {}, is {:.2} % in {:.2} s ({:.1}× production's time at a higher error);",
                    r.label,
                    100.0 * r.net,
                    r.seconds,
                    r.seconds / prod.seconds
                );
            }
        }
    }
    let cycles: Vec<&Row> = rows.iter().filter(|r| r.sweep == "cycles" && r.net > 0.0).collect();
    if !cycles.is_empty() {
        let c = cycles.iter().map(|r| r.net * r.seconds.sqrt()).sum::<f64>() / cycles.len() as f64;
        let t = (c / prod.net).powi(2);
        let _ = writeln!(out, "- Cycles, from its runs here and error ∝ 1/√t (error·√t = {c:.3}), needs {t:.0} s: production is {:.0}× faster;", t / prod.seconds);
    }
    if let Some(d) = find("preset", "draft") {
        let _ = writeln!(out, "- draft is {:.1}× faster than production, at {:.2} %.", prod.seconds / d.seconds, 100.0 * d.net);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_planned_row_is_valid_settings() {
        for (_, _, spec) in plan(false, false).into_iter().chain(plan(true, true)) {
            settings_of(&spec).unwrap();
        }
    }

    #[test]
    fn csv_round_trips_and_pick_prefers_the_cheapest_row_that_meets_the_target() {
        let rows = vec![
            Row { sweep: "preset".into(), label: "draft".into(), settings: "preset=draft".into(), seconds: 0.5, net: 0.12, rel_rmse: 0.12, bias: 0.0, records: 0, texels: 10, gather_rays: 0 },
            Row { sweep: "photons".into(), label: "1,000".into(), settings: "photons=1000;x=\"y\"".into(), seconds: 3.0, net: 0.03, rel_rmse: 0.03, bias: 0.0, records: 5, texels: 10, gather_rays: 7 },
            Row { sweep: "preset".into(), label: "production".into(), settings: "preset=production".into(), seconds: 8.0, net: 0.02, rel_rmse: 0.02, bias: 0.0, records: 5, texels: 10, gather_rays: 7 },
            Row { sweep: "cycles".into(), label: "16 spp".into(), settings: "samples=16".into(), seconds: 1.0, net: 0.01, rel_rmse: 0.01, bias: 0.0, records: 0, texels: 0, gather_rays: 0 },
        ];
        let dir = std::env::temp_dir().join(format!("pb-trade-{}", std::process::id()));
        let args = TradeArgs { scene: "s.glb".into(), reference: dir.clone(), out: dir.clone(), resolution: 16, quick: true, cycles_blend: None, cycles_samples: vec![], quiet: true, only: vec![] };
        write_outputs(&args, &rows).unwrap();
        let back = read_csv(&dir.join("trade.csv")).unwrap();
        assert_eq!(back.len(), 4);
        assert_eq!(back[1].label, "1,000");
        assert_eq!(back[1].settings, "photons=1000;x=\"y\"");
        assert_eq!(pick(&back, 0.05).unwrap().0.label, "1,000");
        assert_eq!(pick(&back, 0.2).unwrap().0.label, "draft");
        let (r, met) = pick(&back, 0.001).unwrap();
        assert!(!met && r.label == "production", "falls back to the most accurate engine row, never Cycles");
        assert!(dir.join("trade.png").exists() && dir.join("trade.md").exists());
        std::fs::remove_dir_all(dir).ok();
    }
}
