"""Preset × denoise → net error against Cycles and seconds: the README's denoising table.

Bakes each scene at draft and preview, with and without the denoiser, three times each in turn
(the median `seconds_total` is quoted), and scores the last bake with
../shared/reference/compare.py. Held-out scenes go through the add-on path
(scripts/blender_bake.py, bpy), cornell_mesh through the release CLI. The held-out folder is the
one `scripts/heldout_check.py --out DIR` filled (its Cycles references are reused).

    python3 scripts/denoise_table.py --heldout DIR [--reps 3] [--scenes room_points,courtyard,...]

After the table, one line per scene sets `draft --denoise` against `preview` (the issue's goal:
`preview`'s error at a fifth of its time or less).
"""
import argparse, json, os, statistics, subprocess, sys, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.path.join(os.path.dirname(ROOT), "shared")
sys.path.insert(0, os.path.join(SHARED, "reference"))
import compare  # noqa: E402

args = None
# Reference and held-out scenes of every kind of room: lit through an open top (courtyard, hdr_court),
# a window (window_room), small lamps (room_points, glass_point), a glass model (glass_monkey).
DEFAULT_SCENES = ["cornell_mesh", "courtyard", "hdr_court", "leaf_shadow", "window_room", "room_points", "glass_point", "glass_monkey"]


def run(kind, scene, preset, dn, reps):
    times = []
    out = os.path.join(args.work, f"{scene}_{preset}_{int(dn)}")
    for _ in range(reps):
        if kind == "addon":
            d = os.path.join(args.heldout, scene)
            cmd = [sys.executable, os.path.join(ROOT, "scripts", "blender_bake.py"), f"{d}/{scene}.blend", "--preset", preset, "--resolution", "128", "--out", out] + (["--set", "denoise=true"] if dn else [])
            ref = f"{d}/cycles"
        else:
            d = os.path.join(SHARED, "reference", scene)
            cmd = [os.path.join(ROOT, "target", "release", "photonbake"), "bake", f"{d}/{scene}.glb", "--preset", preset, "--resolution", "128", "--out", out] + (["--denoise"] if dn else [])
            ref = f"{d}/cycles"
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        r = json.load(open(os.path.join(out, "report.json")))
        times.append(r["seconds_total"])
    rel, bias, missing, net, noise = compare.compare("exr", out, ref, quiet=True)
    dt = r["phases"].get("denoise", 0.0)
    seconds = statistics.median(times)
    print(f"| {scene} | {'add-on' if kind=='addon' else 'CLI'} | {preset} | {'yes' if dn else 'no'} | {net*100:.2f} % | {bias*100:+.2f} % | {seconds:.2f} s | {dt:.2f} s |", flush=True)
    return net, seconds


def main():
    global args
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--heldout", required=True, help="the folder scripts/heldout_check.py --out filled")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--scenes", default=",".join(DEFAULT_SCENES), help="comma-separated; cornell_mesh goes through the CLI, the rest through the add-on")
    args = ap.parse_args()
    args.work = tempfile.mkdtemp(prefix="denoise_table_")
    print("| scene | path | preset | denoise | net | bias | seconds | denoise phase |")
    print("|---|---|---|---|---:|---:|---:|---:|")
    scenes = args.scenes.split(",")
    results = {}
    for scene in scenes:
        kind = "cli" if scene == "cornell_mesh" else "addon"
        for preset in ["draft", "preview"]:
            for dn in [False, True]:
                results[scene, preset, dn] = run(kind, scene, preset, dn, args.reps)
    print()
    for scene in scenes:
        (dn_net, dn_s), (pv_net, pv_s) = results[scene, "draft", True], results[scene, "preview", False]
        met = "met" if dn_net <= pv_net and dn_s * 5 <= pv_s else "not met"
        print(f"{scene}: draft --denoise {dn_net*100:.2f} % in {dn_s:.2f} s, preview {pv_net*100:.2f} % in {pv_s:.2f} s (1/{pv_s/dn_s:.1f} of the time): {met}")


if __name__ == "__main__":
    main()
