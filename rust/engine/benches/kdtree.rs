//! kd-tree benchmarks: build time of a 1M-triangle scene on one thread, and incoherent-ray
//! throughput on a 63k-triangle closed room (the scene `scripts/bench_rays.py` also gives Embree).
//!
//!     cargo bench -p photonbake --bench kdtree                 # build + rays, medians of 5
//!     cargo bench -p photonbake --bench kdtree -- --export DIR # write the room and rays for Embree
//!     cargo bench -p photonbake --bench kdtree -- --rays DIR   # time our tree on exported data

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

fn main() {
    let args: Vec<String> = std::env::args().collect();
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
