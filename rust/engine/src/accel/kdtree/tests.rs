use super::*;
use crate::geometry::{intersect_triangle, Ray, RayPrecomp};
use crate::sampling::{uniform_sphere, Rng};

pub(super) fn brute_force(tris: &[[Vec3; 3]], ray: &Ray) -> Option<(f32, u32)> {
    let pre = RayPrecomp::new(ray.dir);
    let mut best: Option<(f32, u32)> = None;
    for (i, t) in tris.iter().enumerate() {
        let limit = best.map_or(ray.t_max, |b| b.0);
        if let Some(h) = intersect_triangle(ray.origin, &pre, limit, t[0], t[1], t[2]) {
            best = Some((h.t, i as u32));
        }
    }
    best
}

pub(super) fn random_soup(seed: u64, n: usize) -> Vec<[Vec3; 3]> {
    let mut r = Rng::new(seed, 0);
    (0..n)
        .map(|_| {
            let c = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 10.0 - 5.0;
            let s = 0.05 + r.next_f32() * 1.5;
            [0, 1, 2].map(|_| c + uniform_sphere(r.next_2d()) * s)
        })
        .collect()
}

/// A closed cube of `2·k²·6` triangles with axis-aligned faces.
pub(super) fn closed_box(center: Vec3, half: f32, k: usize) -> Vec<[Vec3; 3]> {
    let mut out = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            for i in 0..k {
                for j in 0..k {
                    let corner = |di: usize, dj: usize| {
                        let mut p = Vec3::ZERO;
                        p[axis] = sign * half;
                        p[a] = -half + 2.0 * half * (i + di) as f32 / k as f32;
                        p[b] = -half + 2.0 * half * (j + dj) as f32 / k as f32;
                        center + p
                    };
                    out.push([corner(0, 0), corner(1, 0), corner(1, 1)]);
                    out.push([corner(0, 0), corner(1, 1), corner(0, 1)]);
                }
            }
        }
    }
    out
}

fn check_against_brute_force(tris: Vec<[Vec3; 3]>, rays: &[Ray]) {
    let tree = KdTree::build(tris.clone(), &KdTreeParams::default());
    tree.validate().unwrap();
    for (i, ray) in rays.iter().enumerate() {
        let expect = brute_force(&tris, ray);
        let got = tree.intersect(ray);
        match (expect, got) {
            (None, None) => {}
            (Some((t, _)), Some(h)) => {
                // Distinct triangles can tie at a shared edge; the distance must agree.
                assert!((t - h.t).abs() <= 1e-5 * t.max(1.0), "ray {i}: brute {t} tree {}", h.t);
            }
            (e, g) => panic!("ray {i} {ray:?}: brute force {e:?}, tree {g:?}"),
        }
        assert_eq!(expect.is_some(), tree.occluded(ray), "occlusion of ray {i}");
    }
}

#[test]
fn random_soups_match_brute_force() {
    for seed in 0..4 {
        let tris = random_soup(seed, 300 + 200 * seed as usize);
        let mut r = Rng::new(seed, 1);
        let mut rays = Vec::new();
        for _ in 0..2000 {
            let o = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 14.0 - 7.0;
            rays.push(Ray::new(o, uniform_sphere(r.next_2d())));
        }
        // Axis-aligned rays, both signs, and short segments.
        for k in 0..3 {
            for s in [-1.0f32, 1.0] {
                for _ in 0..100 {
                    let o = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 14.0 - 7.0;
                    let mut d = Vec3::ZERO;
                    d[k] = s;
                    rays.push(Ray::new(o, d));
                    rays.push(Ray::segment(o, d, r.next_f32() * 4.0));
                }
            }
        }
        check_against_brute_force(tris, &rays);
    }
}

/// The walk without AVX2 (a leaf's packets one at a time) finds the bits that the AVX2 walk
/// (two packets per pass) finds, with the same packet reported for the shadow cache. On a CPU
/// without AVX2 both are the same walk.
#[test]
fn the_walk_finds_the_same_bits_with_and_without_avx2() {
    let tris = random_soup(9, 3000);
    // A high traversal cost makes large leaves, of several packets each.
    let tree = KdTree::build(tris, &KdTreeParams { traversal_cost: 400.0, ..KdTreeParams::default() });
    assert!(tree.stats().references as f32 / (tree.stats().leaves - tree.stats().empty_leaves) as f32 > 8.0, "{:?}", tree.stats());
    let mut r = Rng::new(9, 2);
    let keep = |p: u32, u: f32, v: f32| p % 7 != 3 || u < v;
    let mut hits = 0;
    for case in 0..20_000 {
        let o = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 14.0 - 7.0;
        let ray = if case % 2 == 0 { Ray::new(o, uniform_sphere(r.next_2d())) } else { Ray::segment(o, uniform_sphere(r.next_2d()), 3.0) };
        let pre = RayPrecomp::new(ray.dir);
        for any in [false, true] {
            let mut p_plain = None;
            let (plain, dispatched) = match (pre.kz, any) {
                (0, false) => (tree.walk_leaves::<false, 0, false>(&ray, &pre, &keep, &mut p_plain), tree.intersect_filtered(&ray, keep)),
                (1, false) => (tree.walk_leaves::<false, 1, false>(&ray, &pre, &keep, &mut p_plain), tree.intersect_filtered(&ray, keep)),
                (_, false) => (tree.walk_leaves::<false, 2, false>(&ray, &pre, &keep, &mut p_plain), tree.intersect_filtered(&ray, keep)),
                (0, true) => (tree.walk_leaves::<true, 0, false>(&ray, &pre, &keep, &mut p_plain), None),
                (1, true) => (tree.walk_leaves::<true, 1, false>(&ray, &pre, &keep, &mut p_plain), None),
                (_, true) => (tree.walk_leaves::<true, 2, false>(&ray, &pre, &keep, &mut p_plain), None),
            };
            if any {
                // Through the shadow cache's entry, which reports the blocking packet.
                let mut last = Occluder::default();
                assert_eq!(tree.occluded_filtered_cached(&ray, keep, &mut last), plain.is_some(), "case {case}");
                if plain.is_some() {
                    assert_eq!(last.0, p_plain, "case {case}: the blocking packet");
                }
            } else {
                let bits = |h: Option<RayHit>| h.map(|h| (h.t.to_bits(), h.u.to_bits(), h.v.to_bits(), h.prim));
                assert_eq!(bits(dispatched), bits(plain), "case {case}");
                hits += plain.is_some() as usize;
            }
        }
    }
    assert!(hits > 5000, "{hits} hits: the cases must exercise hits");
}

#[test]
fn rays_through_edges_and_vertices_of_a_closed_mesh_never_escape() {
    let tris = closed_box(Vec3::new(0.3, -0.2, 0.1), 1.0, 4);
    let tree = KdTree::build(tris.clone(), &KdTreeParams::default());
    tree.validate().unwrap();
    let mut r = Rng::new(5, 5);
    let mut rays = Vec::new();
    for t in &tris {
        // From inside: through each vertex and each edge midpoint; the box is closed, so every
        // one must hit.
        for target in [t[0], t[1], t[2], (t[0] + t[1]) * 0.5, (t[1] + t[2]) * 0.5, (t[2] + t[0]) * 0.5] {
            let o = Vec3::new(0.3, -0.2, 0.1) + (Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) - 0.5) * 1.5;
            let d = (target - o).normalize();
            let ray = Ray::new(o, d);
            assert!(tree.intersect(&ray).is_some(), "escaped through {target:?} from {o:?}");
            rays.push(ray);
        }
    }
    // From inside along the axes, which walk exactly along split planes of the grid.
    for k in 0..3 {
        for s in [-1.0f32, 1.0] {
            let mut d = Vec3::ZERO;
            d[k] = s;
            for o in [Vec3::new(0.3, -0.2, 0.1), Vec3::new(0.8, 0.3, 0.6), Vec3::new(0.3, 0.3, 0.1)] {
                let ray = Ray::new(o, d);
                assert!(tree.intersect(&ray).is_some(), "axis ray {o:?} {d:?} escaped");
                rays.push(ray);
            }
        }
    }
    check_against_brute_force(tris, &rays);
}

#[test]
fn degenerate_inputs_build_valid_trees() {
    // Empty, one triangle, many coplanar (planar events), all identical, and a zero-area one.
    let flat: Vec<[Vec3; 3]> = (0..200)
        .map(|i| {
            let x = (i % 20) as f32 * 0.1;
            let z = (i / 20) as f32 * 0.1;
            [Vec3::new(x, 0.0, z), Vec3::new(x + 0.1, 0.0, z), Vec3::new(x, 0.0, z + 0.1)]
        })
        .collect();
    let same = vec![[Vec3::ZERO, Vec3::X, Vec3::Y]; 50];
    let zero_area = vec![[Vec3::ZERO, Vec3::X, Vec3::Y], [Vec3::ONE, Vec3::ONE, Vec3::ONE]];
    for tris in [vec![], vec![[Vec3::ZERO, Vec3::X, Vec3::Z]], flat, same, zero_area] {
        let tree = KdTree::build(tris.clone(), &KdTreeParams::default());
        tree.validate().unwrap();
        let mut r = Rng::new(9, 9);
        let rays: Vec<Ray> = (0..500)
            .map(|_| {
                let o = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 4.0 - 2.0;
                Ray::new(o, uniform_sphere(r.next_2d()))
            })
            .collect();
        check_against_brute_force(tris, &rays);
    }
}

#[test]
fn sah_tree_is_much_cheaper_than_brute_force() {
    let tris = closed_box(Vec3::ZERO, 1.0, 40);
    let tree = KdTree::build(tris, &KdTreeParams::default());
    let s = tree.stats();
    assert!(s.leaves > 1000, "{s:?}");
    assert!(s.references < 6 * tree.triangle_count(), "{s:?}");
}

#[test]
fn params_validate_rejects_nonsense() {
    assert!(KdTreeParams::default().validate().is_ok());
    let bad = KdTreeParams { empty_bonus: 1.5, ..Default::default() };
    assert!(bad.validate().unwrap_err().contains("empty_bonus"));
    let bad = KdTreeParams { intersection_cost: f32::NAN, ..Default::default() };
    assert!(bad.validate().is_err());
}

#[test]
fn a_tree_built_on_two_threads_is_the_tree_built_on_one() {
    // Large enough that the top levels build their children in parallel.
    let mut tris = random_soup(11, 60_000);
    tris.extend(closed_box(Vec3::ZERO, 6.0, 60));
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| KdTree::build(tris.clone(), &KdTreeParams::default()))
    };
    let (one, two) = (on(1), on(2));
    let prims = |t: &KdTree| t.leaf_packets.iter().flat_map(|p| p.prims().to_vec()).collect::<Vec<u32>>();
    assert!(one.nodes == two.nodes && prims(&one) == prims(&two) && one.max_depth == two.max_depth);
    assert!(one.nodes.len() > 10_000);
}

#[test]
fn a_build_reports_its_progress_up_to_the_whole_tree() {
    // On one thread and on two (the top children built in parallel): the reports climb by
    // whole percents to 1, and the tree is the one built without them.
    let mut tris = random_soup(12, 40_000);
    tris.extend(closed_box(Vec3::ZERO, 6.0, 40));
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let seen = std::sync::Mutex::new(Vec::new());
        let report = |f: f32| seen.lock().unwrap().push(f);
        let tree = pool.install(|| KdTree::build_reporting(tris.clone(), &KdTreeParams::default(), &report));
        let mut seen = seen.into_inner().unwrap();
        assert_eq!(seen.last(), Some(&1.0), "{threads} thread(s): {seen:?}");
        assert!(seen.len() >= 50, "{threads} thread(s): only {} reports", seen.len());
        // Two threads may deliver their reports out of order, never the same percent twice.
        seen.sort_by(f32::total_cmp);
        assert!(seen.windows(2).all(|w| w[0] < w[1]) && seen[0] > 0.0);
        assert!(tree.nodes == KdTree::build(tris.clone(), &KdTreeParams::default()).nodes);
    }
}

#[test]
fn validate_finds_a_leaf_that_lost_its_triangles() {
    let mut tree = KdTree::build(closed_box(Vec3::ZERO, 1.0, 8), &KdTreeParams::default());
    tree.validate().unwrap();
    let leaf = tree.nodes.iter().position(|n| n.is_leaf() && n.prim_count() > 1).unwrap();
    let n = tree.nodes[leaf];
    // One triangle fewer: the packets no longer hold the leaf's count.
    tree.nodes[leaf] = KdNode::leaf(n.first_packet(), n.prim_count() - 1);
    assert!(tree.validate().unwrap_err().contains(&format!("leaf {leaf}")));
    // Pointing past the packets.
    tree.nodes[leaf] = KdNode::leaf(tree.leaf_packets.len() as u32, n.prim_count());
    assert!(tree.validate().unwrap_err().contains("not in packets"));
}

/// Shadow rays from neighbouring points towards one light, through cut-outs: the cached test
/// answers as the plain walk does on every ray, and its cache does serve some of them (the
/// rays it answers without a walk).
#[test]
fn the_shadow_cache_answers_as_the_walk_does() {
    let mut tris = random_soup(21, 3000);
    tris.extend(closed_box(Vec3::new(0.0, 1.0, 0.0), 1.5, 6));
    tris.push([Vec3::ONE; 3]);
    let tree = KdTree::build(tris.clone(), &KdTreeParams::default());
    // Every third triangle is a cut-out over half of its area.
    let keep = |prim: u32, u: f32, v: f32| prim % 3 != 0 || u > v;
    let mut r = Rng::new(22, 1);
    let (mut blocked, mut served) = (0usize, 0usize);
    for group in 0..300 {
        let light = Vec3::new(r.next_f32() - 0.5, 1.0, r.next_f32() - 0.5) * 12.0;
        let centre = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 10.0 - 5.0;
        let mut last = Occluder::default();
        for k in 0..8 {
            let p = centre + Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 0.2;
            let d = light - p;
            let ray = if group % 7 == 0 { Ray::new(p, d.normalize()) } else { Ray::segment(p, d.normalize(), d.length()) };
            let want = tree.occluded_filtered(&ray, keep);
            let walks = crate::accel::ray_count::this_thread();
            assert_eq!(tree.occluded_filtered_cached(&ray, keep, &mut last), want, "group {group} ray {k}");
            blocked += usize::from(want);
            served += usize::from(crate::accel::ray_count::this_thread() == walks);
        }
    }
    assert!(blocked > 100 && served > blocked / 10, "{blocked} blocked, {served} of them by the cached packet");
}
