//! Photon benchmarks:
//! - k-nearest queries (k = 50) in a 1M-photon map against the kiddo crate, one thread, same
//!   points and queries;
//! - photon tracing + map build of 5M photons in the cornell_mesh reference scene on all cores,
//!   and bytes per stored photon.
//!
//!     cargo bench -p photonbake --bench photons [knn|trace]

use glam::Vec3;
use kiddo::immutable::float::kdtree::ImmutableKdTree;
use kiddo::SquaredEuclidean;
use photonbake::lights::LightSet;
use photonbake::photon::trace::{trace_photons, DirectPhotons, Readers, TraceParams};
use photonbake::photon::NearestHeap;
use photonbake::progress::Progress;
use photonbake::render_scene::RenderScene;
use photonbake::sampling::Rng;
use std::num::NonZero;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn cornell() -> (photonbake::scene::Scene, RenderScene, LightSet) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/cornell_mesh/cornell_mesh.glb");
    let (mut scene, _) = photonbake::scene::gltf_import::load(&path).expect("the cornell_mesh reference scene");
    scene.validate().unwrap();
    let rs = RenderScene::build(&scene, &Default::default(), &mut vec![]);
    let lights = LightSet::build(&scene, &rs);
    (scene, rs, lights)
}

fn knn() {
    let (_, rs, lights) = cornell();
    let maps = trace_photons(&rs, &lights, &TraceParams { photons: 1_000_000, caustic_photons: 0, max_depth: 20, seed: 1, direct_photons: DirectPhotons::All, readers: Readers::Anywhere }, &Progress::none()).unwrap();
    let map = maps.global;
    let points: Vec<[f32; 3]> = map.photons().iter().map(|p| p.pos).collect();
    let mut rng = Rng::new(5, 5);
    let queries: Vec<Vec3> = (0..200_000)
        .map(|_| {
            let p = points[(rng.next_u32() as usize) % points.len()];
            Vec3::from_array(p) + (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 0.02
        })
        .collect();
    let k = 50;
    let kiddo_tree: ImmutableKdTree<f32, u32, 3, 32> = ImmutableKdTree::new_from_slice(&points);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let (mut ours, mut theirs) = (Vec::new(), Vec::new());
    let mut check = (0.0f64, 0.0f64);
    for _ in 0..5 {
        pool.install(|| {
            let mut heap = NearestHeap::new();
            let t = Instant::now();
            let mut acc = 0.0f64;
            for q in &queries {
                map.knn_euclidean(*q, k, f32::INFINITY, &mut heap);
                acc += heap.radius2 as f64;
            }
            ours.push(queries.len() as f64 / t.elapsed().as_secs_f64());
            check.0 = acc;
            let t = Instant::now();
            let mut acc = 0.0f64;
            for q in &queries {
                let r = kiddo_tree.nearest_n::<SquaredEuclidean>(&q.to_array(), NonZero::new(k).unwrap());
                acc += r.last().map_or(0.0, |n| n.distance as f64);
            }
            theirs.push(queries.len() as f64 / t.elapsed().as_secs_f64());
            check.1 = acc;
        });
    }
    assert!((check.0 / check.1 - 1.0).abs() < 1e-3, "both find the same 50th neighbours: {check:?}");
    let (o, t) = (median(ours), median(theirs));
    println!("knn k={k} photons={} queries/s: photonbake {:.0}, kiddo ImmutableKdTree {:.0}, ratio {:.2}", points.len(), o, t, o / t);
    println!("bytes per stored photon: {}", map.bytes_per_photon());
}

fn trace() {
    let (_, rs, lights) = cornell();
    let mut runs = Vec::new();
    let mut stored = 0;
    for seed in 0..3 {
        let t = Instant::now();
        let maps = trace_photons(&rs, &lights, &TraceParams { photons: 5_000_000, caustic_photons: 0, max_depth: 20, seed, direct_photons: DirectPhotons::All, readers: Readers::Anywhere }, &Progress::none()).unwrap();
        runs.push(t.elapsed().as_secs_f64());
        stored = maps.global.len();
    }
    println!(
        "trace+build 5M photons, {} threads: median {:.2} s (runs {:?}), stored {stored}",
        rayon::current_num_threads(),
        median(runs.clone()),
        runs.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>()
    );
}

fn main() {
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-')).unwrap_or_default();
    if filter.is_empty() || filter == "knn" {
        knn();
    }
    if filter.is_empty() || filter == "trace" {
        trace();
    }
}
