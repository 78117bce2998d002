//! kd-tree benchmarks: build time of a 1M-triangle scene on one thread, and incoherent-ray
//! throughput on a 63k-triangle closed room (the scene `scripts/bench_rays.py` also gives Embree).
//!
//!     cargo bench -p photonbake --bench kdtree                 # build + rays, medians of 5
//!     cargo bench -p photonbake --bench kdtree -- --export DIR # write the room and rays for Embree
//!     cargo bench -p photonbake --bench kdtree -- --rays DIR   # time our tree on exported data
//!     cargo bench -p photonbake --bench kdtree -- --export-bundles SCENE.glb DIR [--sky R,G,B] [--limit N]
//!                                          # record a production bake's gather rays (1M)
//!     cargo bench -p photonbake --bench kdtree -- --bundles DIR # single walk and bundle walk on them
//!     cargo bench -p photonbake --bench kdtree -- --count-bundles DIR N # N batches bundled, 5 times, one thread (valgrind)

use glam::Vec3;
use photonbake::accel::{KdTree, KdTreeParams};
use photonbake::geometry::Ray;
use photonbake::testing::{furnished_room, random_rays};
use rayon::prelude::*;
use std::time::Instant;

/// Cost constants from the environment (PB_KT, PB_KI, PB_EB), for tuning runs.
fn params() -> KdTreeParams {
    let get = |k: &str, d: f32| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    let d = KdTreeParams::default();
    KdTreeParams { traversal_cost: get("PB_KT", d.traversal_cost), intersection_cost: get("PB_KI", d.intersection_cost), empty_bonus: get("PB_EB", d.empty_bonus), ..d }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The ray benchmark's room: 63k triangles, or PB_ROOM_TRIANGLES (for checking cost constants
/// on larger scenes).
fn room_and_rays() -> (Vec<[Vec3; 3]>, Vec<(Vec3, Vec3)>) {
    let triangles = std::env::var("PB_ROOM_TRIANGLES").ok().and_then(|v| v.parse().ok()).unwrap_or(63_000);
    let tris = furnished_room(triangles, 6, 42);
    let rays = random_rays(Vec3::new(-3.9, 0.1, -2.9), Vec3::new(3.9, 3.9, 2.9), 1_000_000, 7);
    (tris, rays)
}

fn write_f32(path: &std::path::Path, data: &[f32]) {
    let bytes: Vec<u8> = data.iter().flat_map(|f| f.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

fn read_f32(path: &std::path::Path) -> Vec<f32> {
    std::fs::read(path).unwrap().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

fn time_rays(tree: &KdTree, rays: &[(Vec3, Vec3)], threads: usize) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let mut runs = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        let hits: usize = pool.install(|| {
            rays.par_chunks(4096)
                .map(|c| c.iter().filter(|(o, d)| tree.intersect(&Ray::new(*o, *d)).is_some()).count())
                .sum()
        });
        let dt = t.elapsed().as_secs_f64();
        assert!(hits > rays.len() * 99 / 100, "closed room: every ray should hit ({hits})");
        runs.push(rays.len() as f64 / dt);
    }
    median(runs)
}

/// Bakes `glb` at `production` while recording the rays its final gathers cast, until
/// `limit` rays are recorded (then the bake is cancelled), and writes them with the scene's
/// triangles: `triangles.f32`, `bundles.f32` (origin and direction per ray) and `batches.u32`
/// (rays per gather batch; a batch's rays share its origin).
fn export_bundles(glb: &std::path::Path, dir: &std::path::Path, sky: Option<Vec3>, limit: usize) {
    let (mut scene, _) = photonbake::scene::gltf_import::load(glb).unwrap();
    if let Some(c) = sky {
        scene.world = Some(photonbake::scene::World::uniform(c));
    }
    let settings = photonbake::BakeSettings::preset("production").unwrap();
    // Cancels the bake once the recording is full (it switches itself off at its limit).
    let stop = |_: &str, _: f32| photonbake::gather::record::is_recording();
    photonbake::gather::record::start(limit);
    let progress = photonbake::progress::Progress::new(Some(&stop));
    let result = photonbake::bake(&mut scene, &settings, &progress);
    let batches = photonbake::gather::record::finish();
    assert!(matches!(result, Ok(_) | Err(photonbake::Error::Cancelled)), "the bake failed: {:?}", result.err());
    let rs = photonbake::render_scene::RenderScene::build(&scene, &Default::default(), &mut Vec::new());
    let tris: Vec<f32> = (0..rs.tree.triangle_count() as u32).flat_map(|i| rs.tree.triangle(i).iter().flat_map(|v| v.to_array()).collect::<Vec<_>>()).collect();
    std::fs::create_dir_all(dir).unwrap();
    write_f32(&dir.join("triangles.f32"), &tris);
    write_f32(&dir.join("bundles.f32"), &batches.iter().flat_map(|b| b.dirs.iter().flat_map(move |d| b.origin.to_array().into_iter().chain(d.to_array()))).collect::<Vec<_>>());
    let counts: Vec<u8> = batches.iter().flat_map(|b| (b.dirs.len() as u32).to_le_bytes()).collect();
    std::fs::write(dir.join("batches.u32"), counts).unwrap();
    let rays: usize = batches.iter().map(|b| b.dirs.len()).sum();
    println!("exported {} triangles and {rays} gather rays in {} batches from {} to {}", tris.len() / 9, batches.len(), glb.display(), dir.display());
}

/// A recorded gather batch: its origin and its rays' directions.
type Batch = (Vec3, Vec<Vec3>);

/// The recorded triangles and gather batches.
fn read_bundles(dir: &std::path::Path) -> (Vec<[Vec3; 3]>, Vec<Batch>) {
    let t = read_f32(&dir.join("triangles.f32"));
    let tris = t.chunks_exact(9).map(|c| [Vec3::new(c[0], c[1], c[2]), Vec3::new(c[3], c[4], c[5]), Vec3::new(c[6], c[7], c[8])]).collect();
    let r = read_f32(&dir.join("bundles.f32"));
    let counts: Vec<usize> = std::fs::read(dir.join("batches.u32")).unwrap().chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as usize).collect();
    let mut batches = Vec::new();
    let mut at = 0;
    for n in counts {
        let rays = &r[at * 6..(at + n) * 6];
        batches.push((Vec3::new(rays[0], rays[1], rays[2]), rays.chunks_exact(6).map(|c| Vec3::new(c[3], c[4], c[5])).collect()));
        at += n;
    }
    (tris, batches)
}

/// Rays per second over recorded gather batches, each ray walked alone (`bundled = false`) or
/// in bundles of neighbouring strata; medians of 5.
fn time_batches(tree: &KdTree, batches: &[Batch], threads: usize, bundled: bool) -> (f64, usize) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let rays: usize = batches.iter().map(|b| b.1.len()).sum();
    let mut runs = Vec::new();
    let mut hits = 0;
    for _ in 0..5 {
        let t = Instant::now();
        hits = pool.install(|| {
            batches.par_iter().map(|(o, dirs)| {
                if bundled {
                    let mut found = 0;
                    let inf = [f32::INFINITY; photonbake::accel::BUNDLE_LANES];
                    for chunk in dirs.chunks(photonbake::accel::BUNDLE_LANES) {
                        let mut h = [None; photonbake::accel::BUNDLE_LANES];
                        tree.intersect_bundle(*o, chunk, &inf[..chunk.len()], &mut h[..chunk.len()]);
                        found += h.iter().filter(|h| h.is_some()).count();
                    }
                    found
                } else {
                    dirs.iter().filter(|d| tree.intersect(&Ray::new(*o, **d)).is_some()).count()
                }
            }).sum()
        });
        runs.push(rays as f64 / t.elapsed().as_secs_f64());
    }
    (median(runs), hits)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--export-bundles") {
        let sky = args.iter().position(|a| a == "--sky").map(|k| {
            let c: Vec<f32> = args[k + 1].split(',').map(|x| x.parse().unwrap()).collect();
            Vec3::new(c[0], c[1], c[2])
        });
        let limit = args.iter().position(|a| a == "--limit").map_or(1_000_000, |k| args[k + 1].parse().unwrap());
        export_bundles(std::path::Path::new(&args[i + 1]), std::path::Path::new(&args[i + 2]), sky, limit);
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--bundles") {
        let (tris, batches) = read_bundles(std::path::Path::new(&args[i + 1]));
        let tree = KdTree::build(tris, &params());
        for threads in [1, 2] {
            let (single, hits_single) = time_batches(&tree, &batches, threads, false);
            let (bundled, hits_bundled) = time_batches(&tree, &batches, threads, true);
            assert_eq!(hits_single, hits_bundled, "the bundle walk must find what the single walk finds");
            println!("photonbake_bundle_rays_per_s threads={threads} single={single:.0} bundle={bundled:.0}");
        }
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--export") {
        let dir = std::path::Path::new(&args[i + 1]);
        std::fs::create_dir_all(dir).unwrap();
        let (tris, rays) = room_and_rays();
        write_f32(&dir.join("triangles.f32"), &tris.iter().flat_map(|t| t.iter().flat_map(|v| v.to_array())).collect::<Vec<_>>());
        write_f32(&dir.join("rays.f32"), &rays.iter().flat_map(|(o, d)| o.to_array().into_iter().chain(d.to_array())).collect::<Vec<_>>());
        println!("exported {} triangles and {} rays to {}", tris.len(), rays.len(), dir.display());
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--rays") {
        let dir = std::path::Path::new(&args[i + 1]);
        let t = read_f32(&dir.join("triangles.f32"));
        let tris: Vec<[Vec3; 3]> = t.chunks_exact(9).map(|c| [Vec3::new(c[0], c[1], c[2]), Vec3::new(c[3], c[4], c[5]), Vec3::new(c[6], c[7], c[8])]).collect();
        let r = read_f32(&dir.join("rays.f32"));
        let rays: Vec<(Vec3, Vec3)> = r.chunks_exact(6).map(|c| (Vec3::new(c[0], c[1], c[2]), Vec3::new(c[3], c[4], c[5]))).collect();
        let tree = KdTree::build(tris, &params());
        for threads in [1, 2] {
            println!("photonbake_rays_per_s threads={threads} {:.0}", time_rays(&tree, &rays, threads));
        }
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--count-bundles") {
        // Fixed work for instruction counting under valgrind: the first N recorded gather
        // batches, bundled, on this thread.
        let (tris, batches) = read_bundles(std::path::Path::new(&args[i + 1]));
        let n: usize = args[i + 2].parse().unwrap();
        let tree = KdTree::build(tris, &params());
        let (_, hits) = time_batches(&tree, &batches[..n], 1, true);
        println!("{hits}");
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--count") {
        // Fixed work for instruction counting under valgrind: build, then N rays on this thread.
        let n: usize = args[i + 1].parse().unwrap();
        let (tris, rays) = room_and_rays();
        let tree = KdTree::build(tris, &params());
        let hits = rays[..n].iter().filter(|(o, d)| tree.intersect(&Ray::new(*o, *d)).is_some()).count();
        println!("{hits}");
        return;
    }
    let filter = args.iter().skip(1).find(|a| !a.starts_with('-')).cloned().unwrap_or_default();
    if "build".contains(filter.as_str()) || filter.is_empty() {
        let tris = furnished_room(1_000_000, 24, 3);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let mut runs = Vec::new();
        let mut stats = None;
        for _ in 0..5 {
            let input = tris.clone();
            let t = Instant::now();
            let tree = pool.install(|| KdTree::build(input, &params()));
            runs.push(t.elapsed().as_secs_f64());
            stats = Some(tree.stats());
        }
        println!("kdtree_build_1M triangles={} median_s={:.3} runs={:?}", tris.len(), median(runs.clone()), runs.iter().map(|r| format!("{r:.3}")).collect::<Vec<_>>());
        println!("  {:?}", stats.unwrap());
        // The same build on two threads (the root's children in parallel): the same tree.
        let pool2 = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let mut runs2 = Vec::new();
        for _ in 0..5 {
            let input = tris.clone();
            let t = Instant::now();
            let _tree = pool2.install(|| KdTree::build(input, &params()));
            runs2.push(t.elapsed().as_secs_f64());
        }
        println!("kdtree_build_1M threads=2 median_s={:.3} runs={:?}", median(runs2.clone()), runs2.iter().map(|r| format!("{r:.3}")).collect::<Vec<_>>());
    }
    if "rays".contains(filter.as_str()) || filter.is_empty() {
        let (tris, rays) = room_and_rays();
        let n = tris.len();
        let tree = KdTree::build(tris, &params());
        println!("room triangles={n} {:?}", tree.stats());
        {
            // Coherent: same origin region and close directions.
            let coh: Vec<(Vec3, Vec3)> = (0..1_000_000).map(|i| {
                let a = i as f32 * 1e-6;
                (Vec3::new(0.1, 2.0, 0.2), Vec3::new(a.cos(), (a * 0.7).sin(), a.sin()).normalize())
            }).collect();
            println!("coherent rays_per_s {:.0}", time_rays(&tree, &coh, 1));
        }
        // The same 2000 rays over and over: the nodes and triangles they touch stay in cache, so
        // this is the traversal's speed without memory stalls.
        let few: Vec<_> = rays[..2000].iter().cycle().take(1_000_000).cloned().collect();
        println!("cached rays_per_s {:.0}", time_rays(&tree, &few, 1));
        for threads in [1, 2] {
            println!("rays_per_s threads={threads} {:.0}", time_rays(&tree, &rays, threads));
        }
    }
}
