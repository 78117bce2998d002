"""Speed-up of a whole bake from one thread to two: pairs of CLI bakes run in turn (1 thread,
then 2), so both sides of a pair see the same load on a shared machine.

    cargo build --release -p photonbake-cli
    python scripts/bench_scaling.py [--pairs 7] [--preset production] [--scene FILE.glb]

Prints each pair's wall-clock seconds (report.json's `seconds_total`) and ratio, then the
medians, and the median ratio of every phase.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_SCENE = os.path.join(ROOT, "..", "shared", "reference", "cornell_mesh", "cornell_mesh.glb")


def bake(binary, scene, preset, threads, out):
    subprocess.run([binary, "bake", scene, "--out", out, "--preset", preset, "--threads", str(threads), "--quiet"], check=True)
    with open(os.path.join(out, "report.json")) as f:
        return json.load(f)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=7)
    ap.add_argument("--preset", default="production")
    ap.add_argument("--scene", default=DEFAULT_SCENE)
    ap.add_argument("--binary", default=os.path.join(ROOT, "target", "release", "photonbake"))
    args = ap.parse_args()
    one, two, ratios = [], [], []
    phases = {}
    with tempfile.TemporaryDirectory() as d:
        for i in range(args.pairs):
            a = bake(args.binary, args.scene, args.preset, 1, os.path.join(d, "t1"))
            b = bake(args.binary, args.scene, args.preset, 2, os.path.join(d, "t2"))
            t1, t2 = a["seconds_total"], b["seconds_total"]
            one.append(t1)
            two.append(t2)
            ratios.append(t1 / t2)
            for k, v in a["phases"].items():
                if v > 0.05:
                    phases.setdefault(k, []).append(v / max(b["phases"][k], 1e-9))
            print(f"pair {i + 1}: {t1:.2f} s -> {t2:.2f} s  {t1 / t2:.3f}x", flush=True)
    print(f"median {statistics.median(one):.2f} s -> {statistics.median(two):.2f} s: "
          f"{statistics.median(one) / statistics.median(two):.3f}x (median of pair ratios "
          f"{statistics.median(ratios):.3f}x, range {min(ratios):.3f}-{max(ratios):.3f})")
    for k, r in phases.items():
        print(f"  {k}: median {statistics.median(r):.2f}x")


if __name__ == "__main__":
    sys.exit(main())
