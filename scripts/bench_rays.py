"""Ray throughput of photonbake's kd-tree against Embree (embreex): same triangles, same rays,
same run.

    pip install embreex numpy
    python scripts/bench_rays.py [--repeats 5] [--sponza sponza.glb --sponza-sky 0.6,0.6,0.6]

Two cases:
- **incoherent single rays**: the benchmark room (63k triangles, 1M rays with origins inside
  it), exported by the Rust bench;
- **gather bundles**: the rays that final gathers of a `production` bake actually cast
  (recorded by `benches/kdtree.rs --export-bundles`, 1M rays: cornell_mesh, and Sponza when
  `--sponza` names its .glb), traced by our bundle walk (8 rays from one origin), our single
  walk, and Embree.

embreex exposes only Embree's single-ray `rtcIntersect1` (no packet or stream API), which is
therefore Embree's best mode here; its two-thread figure runs two Python threads over halves of
the rays. The last line reads `gather_bundles_vs_embree=R single_vs_embree=S`: one thread, our
bundle walk on the last scene's gather bundles and our single walk on the incoherent rays, each
over Embree's rate on the same rays in the same run. Each case runs `--rounds` rounds, Embree and
ours in turn; a ratio is the median of the rounds' ratios, so that a shared machine's load, which
changes over minutes, falls on both sides of each ratio alike.
"""
import argparse
import concurrent.futures
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def bench_binary_cmd():
    return ["cargo", "bench", "-q", "-p", "photonbake", "--bench", "kdtree", "--"]


def read_rays(path):
    rays = np.fromfile(path, dtype=np.float32).reshape(-1, 6)
    return np.ascontiguousarray(rays[:, :3]), np.ascontiguousarray(rays[:, 3:])


def embree_scene(tris):
    """An Embree scene of the triangles, its BVH committed."""
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    scene = rtcs.EmbreeScene()
    TriangleMesh(scene, tris)
    scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))  # commit the BVH outside the timing
    return scene


def embree_rates(scene, origins, dirs, repeats):
    """Median rays/s of embreex on one thread and on two; and the hit fraction."""
    one, two = [], []
    half = len(origins) // 2
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        for _ in range(repeats):
            t = time.perf_counter()
            ids = scene.run(origins, dirs)
            one.append(time.perf_counter() - t)
            t = time.perf_counter()
            list(pool.map(lambda s: scene.run(origins[s], dirs[s]), [slice(0, half), slice(half, None)]))
            two.append(time.perf_counter() - t)
    n = len(origins)
    return n / statistics.median(one), n / statistics.median(two), float((ids >= 0).mean())


def median_ratio(pairs):
    """Median over rounds of ours / Embree, from (ours, embree) pairs."""
    return statistics.median(a / b for a, b in pairs)


def our_lines(args, prefix):
    out = subprocess.run(bench_binary_cmd() + args, check=True, capture_output=True, text=True, cwd=REPO).stdout
    return [line.split() for line in out.splitlines() if line.startswith(prefix)]


def incoherent(d, repeats, rounds):
    subprocess.run(bench_binary_cmd() + ["--export", d], check=True, cwd=REPO)
    tris = np.fromfile(os.path.join(d, "triangles.f32"), dtype=np.float32).reshape(-1, 3, 3)
    origins, dirs = read_rays(os.path.join(d, "rays.f32"))
    scene = embree_scene(tris)
    print(f"incoherent rays: {len(tris)} triangles, {len(origins)} rays")
    pairs = {1: [], 2: []}
    for r in range(rounds):
        e1, e2, hit = embree_rates(scene, origins, dirs, repeats)
        ours = {int(p[1].split("=")[1]): float(p[2]) for p in our_lines(["--rays", d], "photonbake_rays_per_s")}
        print(f"  round {r + 1}: embreex {e1 / 1e6:.2f} / {e2 / 1e6:.2f} M rays/s (1 / 2 threads, hit fraction {hit:.4f}), "
              f"photonbake single walk {ours[1] / 1e6:.2f} / {ours[2] / 1e6:.2f}")
        pairs[1].append((ours[1], e1))
        pairs[2].append((ours[2], e2))
    for threads in (1, 2):
        print(f"  photonbake single walk, {threads} thread{'s' if threads > 1 else ''}: median {statistics.median(a for a, _ in pairs[threads]) / 1e6:.2f} M rays/s "
              f"against embreex {statistics.median(b for _, b in pairs[threads]) / 1e6:.2f}: {median_ratio(pairs[threads]):.2f}x (median of the rounds' ratios)")
    return median_ratio(pairs[1])


def bundles(name, glb, sky, d, repeats, rounds):
    export = ["--export-bundles", glb, d, "--limit", "1000000"] + (["--sky", sky] if sky else [])
    subprocess.run(bench_binary_cmd() + export, check=True, cwd=REPO, stdout=subprocess.DEVNULL)
    tris = np.fromfile(os.path.join(d, "triangles.f32"), dtype=np.float32).reshape(-1, 3, 3)
    origins, dirs = read_rays(os.path.join(d, "bundles.f32"))
    scene = embree_scene(tris)
    print(f"gather bundles of a production bake of {name}: {len(tris)} triangles, {len(origins)} rays")
    # Per thread count: (single, embree) and (bundle, embree) pairs, one per round.
    single, bundle = {1: [], 2: []}, {1: [], 2: []}
    for r in range(rounds):
        e1, e2, hit = embree_rates(scene, origins, dirs, repeats)
        line = f"  round {r + 1}: embreex {e1 / 1e6:.2f} / {e2 / 1e6:.2f} M rays/s (1 / 2 threads, hit fraction {hit:.4f})"
        for p in our_lines(["--bundles", d], "photonbake_bundle_rays_per_s"):
            threads = int(p[1].split("=")[1])
            s_rate, b_rate = float(p[2].split("=")[1]), float(p[3].split("=")[1])
            ref = e1 if threads == 1 else e2
            single[threads].append((s_rate, ref))
            bundle[threads].append((b_rate, ref))
            line += f"; {threads} thread{'s' if threads > 1 else ''}: single walk {s_rate / 1e6:.2f}, bundle walk {b_rate / 1e6:.2f}"
        print(line)
    for threads in (1, 2):
        med = lambda pairs: statistics.median(a for a, _ in pairs) / 1e6
        print(f"  photonbake ({threads} thread{'s' if threads > 1 else ''}), medians: embreex {statistics.median(b for _, b in single[threads]) / 1e6:.2f} M rays/s, "
              f"single walk {med(single[threads]):.2f} ({median_ratio(single[threads]):.2f}x embreex), "
              f"bundle walk {med(bundle[threads]):.2f} ({median_ratio(bundle[threads]):.2f}x embreex, "
              f"{statistics.median(b / s for (b, _), (s, _) in zip(bundle[threads], single[threads])):.2f}x single)")
    return median_ratio(bundle[1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5, help="Embree runs per round (their median is the round's rate)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of Embree and ours in turn, per case")
    ap.add_argument("--sponza", help="Sponza's .glb (../shared/scenes/sponza/build.py) for a second bundle case")
    ap.add_argument("--sponza-sky", default="0.6,0.6,0.6", help="uniform sky radiance R,G,B for the Sponza bake")
    args = ap.parse_args()
    cornell = os.path.join(REPO, "..", "shared", "reference", "cornell_mesh", "cornell_mesh.glb")
    with tempfile.TemporaryDirectory() as d:
        single_ratio = incoherent(os.path.join(d, "room"), args.repeats, args.rounds)
        bundle_ratio = bundles("cornell_mesh", cornell, None, os.path.join(d, "cornell_mesh"), args.repeats, args.rounds)
        if args.sponza:
            bundle_ratio = bundles("Sponza", args.sponza, args.sponza_sky, os.path.join(d, "sponza"), args.repeats, args.rounds)
    print(f"gather_bundles_vs_embree={bundle_ratio:.2f} single_vs_embree={single_ratio:.2f}")


if __name__ == "__main__":
    sys.exit(main())
