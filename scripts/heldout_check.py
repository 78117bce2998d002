"""Agreement with Cycles on scenes no parameter was chosen on (scripts/heldout_scenes.py).

    python scripts/heldout_check.py --out DIR [--samples 1024] [--preset production] [--scenes a,b]

For each scene: builds it with ../shared/reference/make_scenes.py, bakes two Cycles references
with different seeds (their difference estimates the reference's own noise, which compare.py's
`net` then removes), merges them, bakes photonbake through the add-on path
(scripts/blender_bake.py, which carries what a .glb drops: radii and the world) and, where the
scene survives glTF, through the CLI, and prints compare.py's figures. Cycles runs are kept in
DIR, so a second call only re-bakes photonbake. Needs bpy, OpenEXR and a release CLI build.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REFERENCE = os.path.join(os.path.dirname(ROOT), "shared", "reference")
MAKE = os.path.join(REFERENCE, "make_scenes.py")
EXTRA = os.path.join(ROOT, "scripts", "heldout_scenes.py")
# Scenes whose every light and material glTF carries (no radius, no area light), with the CLI
# arguments that give back what it drops: the world, as --sky (their .blend's Background), and
# the sun's angle (heldout_scenes.sun_and_sky's 1°).
SUN = ["--sun-angle", "1"]
GLTF_FAITHFUL = {
    "spot_sphere": [], "glass_point": [], "glow_room": [], "glass_monkey": [], "glossy_room": [],
    "glossy_court": ["--sky", "0.45,0.6,0.95,0.5", *SUN], "speckled_court": ["--sky", "0.45,0.6,0.95,0.5", *SUN],
    "courtyard": ["--sky", "0.45,0.6,0.95,0.8", *SUN], "window_room": ["--sky", "0.5,0.65,0.95,1.0", *SUN],
    "leaf_shadow": ["--sky", "0.45,0.6,0.95,0.4", *SUN],
    # Its world's image, written beside the scene by `sky_image` below.
    "hdr_court": ["--sky-image", "{dir}/hdr_sky.exr"],
}


def sky_image(d):
    """hdr_court's sky as an EXR for the CLI (the .blend packs the same pixels)."""
    import OpenEXR
    sys.path.insert(0, os.path.join(ROOT, "scripts"))
    sys.path.insert(0, REFERENCE)
    from heldout_scenes import hdr_sky_pixels
    px = np.ascontiguousarray(hdr_sky_pixels())
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"RGB": px}) as f:
        f.write(os.path.join(d, "hdr_sky.exr"))


def run(cmd, **kw):
    print("+", " ".join(cmd), flush=True)
    return subprocess.run(cmd, check=True, **kw)


def merge_references(seed_dirs, out_dir):
    """Sample-weighted mean of equal-spp references, with each object's relative noise of the
    mean estimated from their spread: for two, rms(a − b)/2 relative to the mean."""
    os.makedirs(out_dir, exist_ok=True)
    metas = [json.load(open(os.path.join(d, "meta.json"))) for d in seed_dirs]
    meta = dict(metas[0], seeds=[m["seed"] for m in metas], samples=sum(m["samples"] for m in metas))
    noise_se = mean_sum = count = 0.0
    for name in metas[0]["objects"]:
        arrays = [np.load(os.path.join(d, name + ".npy")) for d in seed_dirs]
        mask = arrays[0][:, :, 0] != -1
        mean = np.mean(arrays, axis=0)
        mean[~mask] = -1
        np.save(os.path.join(out_dir, name + ".npy"), mean.astype(np.float32))
        diff = (arrays[0] - arrays[1])[mask]
        level = float(mean[mask].mean())
        noise = float(np.sqrt(np.mean(diff ** 2)) / 2 / level)
        seconds = round(sum(m["objects"][name]["seconds"] for m in metas), 2)
        meta["objects"][name] = dict(metas[0]["objects"][name], noise=round(noise, 5), seconds=seconds)
        noise_se += (noise * level) ** 2 * diff.size
        mean_sum += level * diff.size
        count += diff.size
    meta["noise"] = round(float(np.sqrt(noise_se / count) / (mean_sum / count)), 5)
    json.dump(meta, open(os.path.join(out_dir, "meta.json"), "w"), indent=1)
    return meta


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--samples", type=int, default=1024, help="Cycles samples per reference seed")
    ap.add_argument("--preset", default="production")
    ap.add_argument("--scenes", default="room_points,spot_sphere,courtyard,glass_point,area_shapes,window_room,leaf_shadow,hdr_court,glow_room,glass_monkey,glossy_room,glossy_court,speckled_court")
    args = ap.parse_args()
    sys.path.insert(0, REFERENCE)
    import compare

    cli = os.path.join(ROOT, "target", "release", "photonbake")
    rows = []
    for scene in args.scenes.split(","):
        d = os.path.join(os.path.abspath(args.out), scene)
        os.makedirs(d, exist_ok=True)
        blend, glb, cycles = os.path.join(d, f"{scene}.blend"), os.path.join(d, f"{scene}.glb"), os.path.join(d, "cycles")
        if not os.path.exists(blend):
            run([sys.executable, MAKE, "--extra", EXTRA, "build", scene, blend])
            run([sys.executable, MAKE, "gltf", blend, glb])
        if not os.path.exists(os.path.join(cycles, "meta.json")):
            seeds = []
            for seed in (1, 2):
                sd = os.path.join(d, f"cycles_seed{seed}")
                if not os.path.exists(os.path.join(sd, "meta.json")):
                    run([sys.executable, MAKE, "reference", blend, sd, "--samples", str(args.samples), "--seed", str(seed)])
                seeds.append(sd)
            merge_references(seeds, cycles)
        meta = json.load(open(os.path.join(cycles, "meta.json")))
        cycles_s = sum(o["seconds"] for o in meta["objects"].values())
        paths = [("add-on", [sys.executable, os.path.join(ROOT, "scripts", "blender_bake.py"), blend])]
        if scene in GLTF_FAITHFUL:
            if scene == "hdr_court":
                sky_image(d)
            paths.append(("CLI", [cli, "bake", glb] + [a.replace("{dir}", d) for a in GLTF_FAITHFUL[scene]]))
        for label, cmd in paths:
            out = os.path.join(d, f"photonbake_{label}")
            shutil.rmtree(out, ignore_errors=True)
            run(cmd + ["--out", out, "--preset", args.preset, "--resolution", "128"], stdout=subprocess.DEVNULL)
            report = json.load(open(os.path.join(out, "report.json")))
            rel, bias, missing, net, noise = compare.compare("exr", out, cycles)
            rows.append((scene, label, net, rel, bias, noise, report["seconds_total"], cycles_s, meta["samples"]))
    print(f"\n| scene | path | net | rel_rmse | bias | Cycles noise | photonbake s | Cycles s (spp) |")
    print("|---|---|---|---|---|---|---|---|")
    for scene, label, net, rel, bias, noise, secs, cyc, spp in rows:
        print(f"| {scene} | {label} | {net * 100:.2f} % | {rel * 100:.2f} % | {bias * 100:+.2f} % | {noise * 100:.2f} % | {secs:.1f} | {cyc:.0f} ({spp}) |")


if __name__ == "__main__":
    sys.exit(main())
