//! Mutation test of the glTF loader: valid files, mutated (byte flips, truncation, chunk
//! lengths, JSON edits: wrong types, huge counts, bad accessors and buffer views), must load or
//! fail with an error — never panic, hang or allocate without bound. CI runs a fixed number of
//! seeded cases; `scripts/mutate_gltf.sh` runs the long version (`PHOTONBAKE_MUTATIONS=N`).

use photonbake::bake::bake;
use photonbake::progress::Progress;
use photonbake::sampling::Rng;
use photonbake::settings::BakeSettings;
use photonbake::scene::gltf_import::load_bytes;
use serde_json::Value;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

fn corpus() -> Vec<(String, Vec<u8>)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut files = vec![root.join("scenes/cornell_box.glb")];
    for s in ["cornell_mesh", "caustics", "point_plane", "outdoor", "cornell"] {
        files.push(root.join(format!("../shared/reference/{s}/{s}.glb")));
    }
    files.into_iter().filter_map(|p| std::fs::read(&p).ok().map(|b| (p.display().to_string(), b))).collect()
}

fn split_glb(b: &[u8]) -> (Value, Vec<u8>) {
    let n = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    let json = serde_json::from_slice(&b[20..20 + n]).unwrap();
    let bin = b.get(20 + n + 8..).map(|x| x.to_vec()).unwrap_or_default();
    (json, bin)
}

fn join_glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    let mut js = serde_json::to_vec(json).unwrap();
    while js.len() % 4 != 0 {
        js.push(b' ');
    }
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((12 + 8 + js.len() + 8 + bin.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(js.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F534Au32.to_le_bytes());
    out.extend_from_slice(&js);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x004E4942u32.to_le_bytes());
    out.extend_from_slice(bin);
    out
}

/// Every number, string or array slot of a JSON document, as a path.
fn slots(v: &Value, path: &mut Vec<Value>, out: &mut Vec<Vec<Value>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                path.push(Value::String(k.clone()));
                out.push(path.clone());
                slots(x, path, out);
                path.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(Value::from(i));
                out.push(path.clone());
                slots(x, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

fn at<'a>(v: &'a mut Value, path: &[Value]) -> Option<&'a mut Value> {
    let mut cur = v;
    for p in path {
        cur = match p {
            Value::String(k) => cur.get_mut(k.as_str())?,
            Value::Number(i) => cur.get_mut(i.as_u64()? as usize)?,
            _ => return None,
        };
    }
    Some(cur)
}

fn mutate(bytes: &[u8], rng: &mut Rng) -> Vec<u8> {
    let r = rng.next_u32() % 8;
    let mut b = bytes.to_vec();
    match r {
        0 => {
            // Byte flips.
            for _ in 0..1 + rng.next_u32() % 16 {
                let i = rng.next_u32() as usize % b.len();
                b[i] ^= 1 << (rng.next_u32() % 8);
            }
            b
        }
        1 => {
            b.truncate(rng.next_u32() as usize % b.len());
            b
        }
        2 => {
            // A chunk or header length field.
            let field = [8usize, 12, 20 + u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize][rng.next_u32() as usize % 3];
            if field + 4 <= b.len() {
                let v = [0u32, 1, 3, u32::MAX, u32::MAX / 2, rng.next_u32()][rng.next_u32() as usize % 6];
                b[field..field + 4].copy_from_slice(&v.to_le_bytes());
            }
            b
        }
        _ => {
            let (mut json, mut bin) = split_glb(bytes);
            let mut all = Vec::new();
            slots(&json, &mut Vec::new(), &mut all);
            // Half the JSON edits aim at what the mesh reader walks.
            if r >= 5 {
                let data = ["accessors", "bufferViews", "meshes", "buffers"];
                all.retain(|p| p.first().and_then(Value::as_str).is_some_and(|k| data.contains(&k)));
            }
            let edits = 1 + rng.next_u32() % 3;
            for _ in 0..edits {
                let path = &all[rng.next_u32() as usize % all.len()];
                let huge = [u32::MAX as u64, 1 << 31, 1 << 40, 4_000_000_000u64][rng.next_u32() as usize % 4];
                let replacement = match rng.next_u32() % 9 {
                    0 => Value::from(huge),
                    1 => Value::from(-1),
                    2 => Value::String("x".into()),
                    3 => Value::Null,
                    4 => Value::Array(vec![]),
                    5 => serde_json::json!({}),
                    6 => Value::from(f64::MAX),
                    7 => Value::from(rng.next_u32() % 64),
                    _ => Value::from(0),
                };
                if let Some(slot) = at(&mut json, path) {
                    *slot = replacement;
                }
            }
            // Sometimes lie about the binary chunk too.
            if r == 7 {
                bin.truncate(bin.len() / 2);
            }
            join_glb(&json, &bin)
        }
    }
}

fn bake_small(scene: &mut photonbake::scene::Scene, what: &str) {
    let mut settings = BakeSettings::preset("draft").unwrap();
    settings.photons = 2000;
    settings.caustic_photons = 2000;
    for m in &mut scene.meshes {
        m.resolution = 8;
    }
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| bake(scene, &settings, &Progress::none())));
    match r {
        Ok(Ok(out)) => {
            for m in &out.images {
                let finite = m.lightmap.iter().chain(m.caustics.iter().flatten()).all(|t| t.is_finite() && t.min_element() >= 0.0);
                assert!(finite, "{what}: object '{}' has a texel that is not finite and non-negative", m.name);
            }
        }
        Ok(Err(_)) => {}
        Err(_) => panic!("{what}: the bake panicked"),
    }
}

fn run(cases: usize, seed: u64) {
    let files = corpus();
    assert!(!files.is_empty());
    let panics = AtomicUsize::new(0);
    let (mut ok, mut err, mut baked) = (0usize, 0usize, 0usize);
    let mut slowest = Duration::ZERO;
    for i in 0..cases {
        let mut rng = Rng::for_item(seed, 0x6171, i as u64);
        let (name, bytes) = &files[i % files.len()];
        let m = mutate(bytes, &mut rng);
        let t = Instant::now();
        let r = std::panic::catch_unwind(|| load_bytes(&m, None, "mutated.glb"));
        let dt = t.elapsed();
        slowest = slowest.max(dt);
        match r {
            Ok(Ok((mut scene, _))) => {
                ok += 1;
                // Some loaded ones are baked too: what the loader let through must not break the
                // pipeline either (an error is fine, a panic or a NaN texel is not).
                if ok % 8 == 1 {
                    bake_small(&mut scene, &format!("case {i} of {name}"));
                    baked += 1;
                }
            }
            Ok(Err(e)) => {
                let msg = e.to_string();
                assert!(msg.starts_with("mutated.glb"), "case {i} of {name}: error does not name the file: {msg}");
                assert!(!msg.contains("the parser failed") && !msg.contains("accessor data out of range") && !msg.contains("panicked"), "case {i} of {name}: a caught panic: {msg}");
                err += 1;
            }
            Err(_) => {
                panics.fetch_add(1, Ordering::Relaxed);
                panic!("case {i} of {name}: the loader panicked");
            }
        }
        assert!(dt < Duration::from_secs(5), "case {i} of {name}: took {dt:?}");
    }
    eprintln!("{cases} mutated files: {ok} loaded ({baked} of them baked), {err} rejected with an error, 0 panics, slowest load {slowest:?}");
}

#[test]
fn mutated_gltf_files_load_or_fail_cleanly() {
    let cases = std::env::var("PHOTONBAKE_MUTATIONS").ok().and_then(|v| v.parse().ok()).unwrap_or(3000);
    let seed = std::env::var("PHOTONBAKE_MUTATION_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(1);
    run(cases, seed);
}
