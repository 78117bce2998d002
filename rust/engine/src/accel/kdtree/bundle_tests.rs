//! Bundles against the single walk (bit for bit, ties included) and brute force.

use super::bundle::{Outcome, BUNDLE_LANES};
use super::tests::{brute_force, closed_box, random_soup};
use super::*;
use crate::geometry::Ray;
use crate::sampling::{uniform_sphere, Rng};

type Bits = Option<(u32, u32, u32, u32)>;

fn bits(h: Option<RayHit>) -> Bits {
    h.map(|h| (h.t.to_bits(), h.u.to_bits(), h.v.to_bits(), h.prim))
}

/// A cut-out: every third triangle is not there, and another third only where u ≤ v.
fn cut_out(p: u32, u: f32, v: f32) -> bool {
    p % 3 != 0 && !(p % 3 == 1 && u > v)
}

/// One bundle: a shared origin, its directions and segment lengths.
struct Bundle {
    origin: Vec3,
    dirs: Vec<Vec3>,
    t_max: Vec<f32>,
}

#[derive(Default, Debug)]
struct Tally {
    walked: usize,
    on_plane: usize,
    hits: usize,
}

/// Checks every bundle against the single walk (all four queries) and brute force, and counts
/// how many the bundle walk finished itself.
fn check(tris: &[[Vec3; 3]], bundles: &[Bundle]) -> Tally {
    let tree = KdTree::build(tris.to_vec(), &KdTreeParams::default());
    tree.validate().unwrap();
    let mut tally = Tally::default();
    for (b, bundle) in bundles.iter().enumerate() {
        let n = bundle.dirs.len();
        let rays: Vec<Ray> = bundle.dirs.iter().zip(&bundle.t_max).map(|(d, t)| Ray::segment(bundle.origin, *d, *t)).collect();
        let mut hits = vec![None; n];
        tree.intersect_bundle(bundle.origin, &bundle.dirs, &bundle.t_max, &mut hits);
        let mut filtered = vec![None; n];
        tree.intersect_bundle_filtered(bundle.origin, &bundle.dirs, &bundle.t_max, cut_out, &mut filtered);
        let blocked = tree.occluded_bundle(bundle.origin, &bundle.dirs, &bundle.t_max);
        let blocked_filtered = tree.occluded_bundle_filtered(bundle.origin, &bundle.dirs, &bundle.t_max, cut_out);
        for (l, ray) in rays.iter().enumerate() {
            let single = tree.intersect(ray);
            assert_eq!(bits(hits[l]), bits(single), "bundle {b} lane {l}: {ray:?}");
            assert_eq!(bits(filtered[l]), bits(tree.intersect_filtered(ray, cut_out)), "filtered: bundle {b} lane {l}: {ray:?}");
            assert_eq!(blocked >> l & 1 == 1, tree.occluded(ray), "occlusion: bundle {b} lane {l}");
            assert_eq!(blocked_filtered >> l & 1 == 1, tree.occluded_filtered(ray, cut_out), "filtered occlusion: bundle {b} lane {l}");
            match (brute_force(tris, ray), single) {
                (None, None) => {}
                (Some((t, _)), Some(h)) => assert!((t - h.t).abs() <= 1e-5 * t.max(1.0), "bundle {b} lane {l}: brute {t}, tree {}", h.t),
                (e, g) => panic!("bundle {b} lane {l}: brute force {e:?}, tree {g:?}"),
            }
            tally.hits += single.is_some() as usize;
        }
        // The portable walk (the public calls take the AVX2 one where the CPU has it).
        let mut portable = vec![None; n];
        match tree.walk_bundle::<false>(bundle.origin, &bundle.dirs, &bundle.t_max, &|_, _, _| true, &mut portable) {
            Outcome::Walked => {
                tally.walked += 1;
                assert_eq!(portable.iter().map(|h| bits(*h)).collect::<Vec<_>>(), hits.iter().map(|h| bits(*h)).collect::<Vec<_>>(), "portable walk: bundle {b}");
            }
            Outcome::OnSplitPlane => tally.on_plane += 1,
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            check_leaf_tests(&tree, bundle, b, &hits, &filtered, [blocked, blocked_filtered]);
        }
    }
    tally
}

/// The AVX2 walk with every leaf tested for all lanes at once, and with every leaf tested for
/// each lane in turn, finds what the dispatched walk finds (closest hits with and without the
/// cut-out, and blocked rays through it).
#[cfg(target_arch = "x86_64")]
fn check_leaf_tests(tree: &KdTree, bundle: &Bundle, b: usize, hits: &[Option<RayHit>], filtered: &[Option<RayHit>], blocked: [u32; 2]) {
    let n = bundle.dirs.len();
    let all = |h: &[Option<RayHit>]| h.iter().map(|h| bits(*h)).collect::<Vec<_>>();
    let walks: [(&str, Walk); 2] = [("all lanes at once", walk_avx2::<0>), ("each lane in turn", walk_avx2::<{ BUNDLE_LANES as u32 }>)];
    for (name, walk) in walks {
        let (mut closest, mut closest_cut) = (vec![None; n], vec![None; n]);
        if walk(tree, bundle, false, false, &mut closest) == Outcome::OnSplitPlane {
            continue;
        }
        walk(tree, bundle, false, true, &mut closest_cut);
        assert_eq!(all(&closest), all(hits), "{name}: bundle {b}");
        assert_eq!(all(&closest_cut), all(filtered), "{name}, filtered: bundle {b}");
        for (cut, expected) in [false, true].into_iter().zip(blocked) {
            let mut any = vec![None; n];
            walk(tree, bundle, true, cut, &mut any);
            let found = any.iter().enumerate().fold(0, |m, (l, h)| m | ((h.is_some() as u32) << l));
            assert_eq!(found, expected, "{name}, occlusion (cut-out {cut}): bundle {b}");
        }
    }
}

/// `walk_avx2(tree, bundle, any_hit, cut_out, hits)`.
#[cfg(target_arch = "x86_64")]
type Walk = fn(&KdTree, &Bundle, bool, bool, &mut [Option<RayHit>]) -> Outcome;

#[cfg(target_arch = "x86_64")]
fn walk_avx2<const EACH: u32>(tree: &KdTree, bundle: &Bundle, any: bool, cut: bool, hits: &mut [Option<RayHit>]) -> Outcome {
    let (o, d, t) = (bundle.origin, &bundle.dirs[..], &bundle.t_max[..]);
    // SAFETY: the caller checked that the CPU has AVX2.
    unsafe {
        match (any, cut) {
            (false, false) => tree.walk_bundle_avx2::<false, EACH>(o, d, t, &|_, _, _| true, hits),
            (false, true) => tree.walk_bundle_avx2::<false, EACH>(o, d, t, &cut_out, hits),
            (true, false) => tree.walk_bundle_avx2::<true, EACH>(o, d, t, &|_, _, _| true, hits),
            (true, true) => tree.walk_bundle_avx2::<true, EACH>(o, d, t, &cut_out, hits),
        }
    }
}

/// Eight directions from neighbouring cells of a stratified hemisphere around `normal`, as a
/// final gather casts them.
fn gather_like(r: &mut Rng, normal: Vec3, n: usize) -> Vec<Vec3> {
    let frame = crate::geometry::Frame::from_normal(normal);
    let (band, first) = (r.next_f32() * 0.9, r.next_f32() * std::f32::consts::TAU);
    (0..n)
        .map(|i| {
            let sin2 = (band + 0.1 * r.next_f32()).min(0.999);
            let phi = first + 0.15 * (i as f32 + r.next_f32());
            let (s, c) = (sin2.sqrt(), (1.0 - sin2).sqrt());
            frame.to_world(Vec3::new(s * phi.cos(), s * phi.sin(), c))
        })
        .collect()
}

fn random_point(r: &mut Rng, half: f32) -> Vec3 {
    (Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 2.0 - 1.0) * half
}

#[test]
fn bundles_in_random_soups_find_the_single_walks_hits() {
    for seed in 0..3 {
        let mut tris = random_soup(seed, 400);
        // Degenerate triangles, and exact duplicates: two triangles at the same distance, where
        // only the order of the tests decides which one is reported.
        tris.push([Vec3::ZERO, Vec3::X, Vec3::X * 2.0]);
        tris.push([Vec3::ONE; 3]);
        for i in 0..40 {
            tris.push(tris[i * 7]);
        }
        let mut r = Rng::new(seed, 3);
        let mut bundles = Vec::new();
        for b in 0..600 {
            let origin = random_point(&mut r, 6.0);
            let n = 1 + b % BUNDLE_LANES;
            let normal = uniform_sphere(r.next_2d());
            let dirs = if b % 3 == 0 { (0..n).map(|_| uniform_sphere(r.next_2d())).collect() } else { gather_like(&mut r, normal, n) };
            let t_max = (0..n).map(|l| if (b + l) % 4 == 0 { r.next_f32() * 5.0 } else { f32::INFINITY }).collect();
            bundles.push(Bundle { origin, dirs, t_max });
        }
        // Bundles aimed at the duplicated triangles' centres.
        for i in 0..40 {
            let target = (tris[i * 7][0] + tris[i * 7][1] + tris[i * 7][2]) / 3.0;
            let origin = target + uniform_sphere(r.next_2d()) * 3.0;
            let dirs: Vec<Vec3> = (0..BUNDLE_LANES).map(|l| ((target - origin).normalize() + uniform_sphere(r.next_2d()) * 0.01 * l as f32).normalize()).collect();
            bundles.push(Bundle { origin, t_max: vec![f32::INFINITY; dirs.len()], dirs });
        }
        let tally = check(&tris, &bundles);
        assert!(tally.walked > bundles.len() * 9 / 10 && tally.hits > 500, "{tally:?}");
    }
}

#[test]
fn bundles_on_and_along_split_planes_find_the_single_walks_hits() {
    // A closed box on a grid: its split planes lie on the faces and grid lines, and origins
    // are put exactly on those coordinates, with directions lying in the planes.
    let tris = closed_box(Vec3::ZERO, 1.0, 4);
    let grid = [-1.0f32, -0.5, 0.0, 0.5, 1.0];
    let mut r = Rng::new(17, 17);
    let mut bundles = Vec::new();
    for b in 0..800 {
        let mut origin = random_point(&mut r, 0.9);
        let on_grid = b % 2 == 0;
        if on_grid {
            origin[b % 3] = grid[1 + (b / 3) % 3];
        }
        let normal = uniform_sphere(r.next_2d());
        let mut dirs = gather_like(&mut r, normal, BUNDLE_LANES);
        if b % 4 == 0 {
            // Some directions in the plane through the origin (a zero component).
            for d in dirs.iter_mut().step_by(2) {
                d[b % 3] = 0.0;
                *d = d.normalize();
            }
        }
        if b % 5 == 0 {
            // Along the axes, both ways.
            for (l, d) in dirs.iter_mut().enumerate() {
                *d = Vec3::ZERO;
                d[l % 3] = if l % 2 == 0 { 1.0 } else { -1.0 };
            }
        }
        bundles.push(Bundle { origin, t_max: vec![f32::INFINITY; dirs.len()], dirs });
    }
    let tally = check(&tris, &bundles);
    // The box is closed: every ray hits. Origins on a split plane fall back, the rest do not.
    assert_eq!(tally.hits, bundles.len() * BUNDLE_LANES, "{tally:?}");
    assert!(tally.on_plane > 0 && tally.walked > bundles.len() / 2, "{tally:?}");
}

#[test]
fn an_empty_tree_and_rays_that_miss_it_give_no_hits() {
    let tree = KdTree::build(vec![], &KdTreeParams::default());
    let mut hits = [Some(RayHit { t: 1.0, u: 0.0, v: 0.0, prim: 0 }); 3];
    tree.intersect_bundle(Vec3::ZERO, &[Vec3::X, Vec3::Y, Vec3::Z], &[f32::INFINITY; 3], &mut hits);
    assert_eq!(hits, [None; 3]);
    let tree = KdTree::build(closed_box(Vec3::ZERO, 1.0, 2), &KdTreeParams::default());
    // From outside, pointing away.
    assert_eq!(tree.occluded_bundle(Vec3::new(5.0, 0.0, 0.0), &[Vec3::X, Vec3::Y, -Vec3::X], &[f32::INFINITY; 3]), 0b100);
}
