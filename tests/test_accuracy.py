"""Agreement with the Cycles references (../shared/reference), judged by compare.py's `net`
figure (relative RMSE with the reference's own noise removed), and the cache's record budget."""
import json

import pytest

from conftest import REFERENCE, bake_cli

# (scene, preset, limit, CLI arguments): the targets of the engine-core and final-gather issues,
# and the outdoor scene through glTF with its .blend's world given back as --sky (without it the
# scene is 32 % too dark: glTF carries no world light).
TARGETS = [
    ("cornell_mesh", "preview", 0.08, ()),
    ("caustics", "preview", 0.12, ()),
    ("cornell_mesh", "production", 0.025, ()),
    ("caustics", "production", 0.04, ()),
    ("cornell_mesh", "draft", 0.15, ()),
    ("outdoor", "production", 0.025, ("--sky", "0.5,0.65,0.9,0.6")),
]


@pytest.mark.parametrize("scene,preset,limit,extra", TARGETS)
def test_agreement_with_cycles(cli, compare, tmp_path, scene, preset, limit, extra):
    # The references are 128×128 per object.
    out = bake_cli(cli, REFERENCE / scene / f"{scene}.glb", tmp_path / "out", preset, "--resolution", "128", *extra)
    rel, bias, missing, net, noise = compare.compare("exr", str(out), str(REFERENCE / scene / "cycles"), quiet=True)
    report = json.loads((out / "report.json").read_text())
    print(f"{scene} {preset}: net {net:.4f} rel_rmse {rel:.4f} bias {bias:+.4f} in {report['seconds_total']:.2f} s")
    assert not missing, missing
    assert net <= limit, f"{scene} {preset}: net {net:.4f} > {limit}"


def test_production_cache_records_are_at_most_a_tenth_of_the_texels(cli, tmp_path):
    out = bake_cli(cli, REFERENCE / "cornell_mesh" / "cornell_mesh.glb", tmp_path / "out", "production", "--resolution", "128")
    report = json.loads((out / "report.json").read_text())
    records, texels = report["irradiance_cache"]["records"], report["texels"]
    print(f"records {records} of {texels} texels ({records / texels:.3f})")
    assert 0 < records <= 0.10 * texels


def test_no_caustic_map_without_specular_surfaces(cli, tmp_path):
    out = bake_cli(cli, REFERENCE / "cornell_mesh" / "cornell_mesh.glb", tmp_path / "out", "draft")
    assert not list(out.glob("*.caustics.exr"))
    out = bake_cli(cli, REFERENCE / "caustics" / "caustics.glb", tmp_path / "out2", "draft")
    assert (out / "Room.caustics.exr").exists()
    # Mirror and glass balls have nothing diffuse: no lightmap.
    assert not (out / "GlassBall.lightmap.exr").exists() and not (out / "MirrorBall.lightmap.exr").exists()
