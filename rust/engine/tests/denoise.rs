//! The denoiser against the one thing it must never do: mix texels of different charts. Two
//! quads lie edge to edge on the ground under a uniform sky, and side by side in one image
//! with no gutter between them; one is open to the sky, the other is covered by a lid 2 cm
//! above it. A filter that did not know its charts would carry the open quad's sky into the
//! covered one's texels along their common column.

use glam::{Vec2, Vec3};
use photonbake::progress::Progress;
use photonbake::scene::{Material, Mesh, Scene, World};
use photonbake::testing::soup_mesh;
use photonbake::{bake, BakeOutput, BakeSettings};

const RES: usize = 16;

fn two_quads() -> Scene {
    let mut s = Scene::new("open and covered");
    s.materials.push(Material { name: "grey".into(), base_color: Vec3::splat(0.5), ..Default::default() });
    let p = |x: f32, y: f32, z: f32| Vec3::new(x, y, z);
    // Open quad x ∈ [0, 1] on the image's left half, covered quad x ∈ [1.01, 2] on its right:
    // two surfaces 1 cm apart (quads that shared their edge would be one smooth surface cut
    // by a seam, which the filter may cross).
    let mut quads = Mesh {
        name: "Quads".into(),
        positions: vec![p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(1.0, 1.0, 0.0), p(0.0, 1.0, 0.0), p(1.01, 0.0, 0.0), p(2.0, 0.0, 0.0), p(2.0, 1.0, 0.0), p(1.01, 1.0, 0.0)],
        normals: Some(vec![Vec3::Z; 8]),
        indices: vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]],
        material_indices: vec![0; 4],
        resolution: RES as u32,
        ..Default::default()
    };
    quads.lightmap_uvs = Some(quads.positions.iter().map(|q| Vec2::new(if q.x > 1.0 { 0.5 + (q.x - 1.01) / 1.98 } else { q.x / 2.0 }, 1.0 - q.y)).collect());
    s.meshes.push(quads);
    // The covered quad's lid, 2 cm up, reaching 30 cm past it on its three open sides (not
    // over the open quad).
    let lid = |z: f32| [[p(1.01, -0.3, z), p(2.3, -0.3, z), p(2.3, 1.3, z)], [p(1.01, -0.3, z), p(2.3, 1.3, z), p(1.01, 1.3, z)]];
    let mut cover = soup_mesh("Lid", &lid(0.02), 0, 8);
    cover.bake = false;
    s.meshes.push(cover);
    s.world = Some(World::uniform(Vec3::splat(1.0)));
    s
}

fn bake_quads(denoise: bool) -> BakeOutput {
    let mut settings = BakeSettings::preset("draft").unwrap();
    settings.denoise = denoise;
    // Few photons: wide discs, so that the filter reaches well past the texels on both sides of
    // the quads' common edge.
    settings.photons = 5000;
    bake(&mut two_quads(), &settings, &Progress::none()).unwrap()
}

/// The mean of one column of the image (every row is baked).
fn column(out: &BakeOutput, x: usize) -> f32 {
    let image = out.image_of("Quads").unwrap();
    (0..RES).map(|y| image.lightmap[y * RES + x].x).sum::<f32>() / RES as f32
}

#[test]
fn the_denoiser_never_carries_one_chart_into_its_neighbour() {
    let (plain, denoised) = (bake_quads(false), bake_quads(true));
    assert!(denoised.report.phases.get("denoise").is_some());
    let (x_open, x_covered) = (RES / 2 - 1, RES / 2);
    let (open, covered) = (column(&plain, x_open), column(&plain, x_covered));
    let (open_d, covered_d) = (column(&denoised, x_open), column(&denoised, x_covered));
    // Very different brightness, side by side (1.02 and 0.045 when this test was written).
    assert!(open > 10.0 * covered, "open {open} covered {covered}");
    // Each column keeps its own level (1.00 and 0.040 with the denoiser). A filter blind to the
    // charts made them 0.64 and 0.40.
    assert!(covered_d < 1.5 * covered, "covered {covered} -> {covered_d}");
    assert!(open_d > 0.9 * open, "open {open} -> {open_d}");
}
