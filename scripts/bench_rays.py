"""Incoherent-ray throughput of photonbake's kd-tree against Embree (embreex), same triangles,
same rays, same run.

    pip install embreex numpy
    python scripts/bench_rays.py [--repeats 5]

Exports the benchmark room (63k triangles, 1M rays with origins inside it) with the Rust bench,
times embreex's `run` (closest hit, one thread: embreex traces from a single Python call) and
then photonbake's tree on 1 and 2 threads. Prints medians and the ratio.
"""
import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np


def bench_binary_cmd():
    return ["cargo", "bench", "-q", "-p", "photonbake", "--bench", "kdtree", "--"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    with tempfile.TemporaryDirectory() as d:
        subprocess.run(bench_binary_cmd() + ["--export", d], check=True)
        tris = np.fromfile(os.path.join(d, "triangles.f32"), dtype=np.float32).reshape(-1, 3, 3)
        rays = np.fromfile(os.path.join(d, "rays.f32"), dtype=np.float32).reshape(-1, 6)
        origins = np.ascontiguousarray(rays[:, :3])
        dirs = np.ascontiguousarray(rays[:, 3:])
        scene = rtcs.EmbreeScene()
        TriangleMesh(scene, tris)
        scene.run(origins[:1000], dirs[:1000])  # commit the BVH outside the timing
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            ids = scene.run(origins, dirs)
            times.append(time.perf_counter() - t)
        hit = float((ids >= 0).mean())
        embree = len(rays) / statistics.median(times)
        print(f"embreex: {len(tris)} triangles, {len(rays)} rays, hit fraction {hit:.4f}, "
              f"median {embree / 1e6:.2f} M rays/s (1 thread)")
        out = subprocess.run(bench_binary_cmd() + ["--rays", d], check=True, capture_output=True, text=True).stdout
        ours = {}
        for line in out.splitlines():
            if line.startswith("photonbake_rays_per_s"):
                parts = line.split()
                ours[int(parts[1].split("=")[1])] = float(parts[2])
        for threads, rate in sorted(ours.items()):
            print(f"photonbake: median {rate / 1e6:.2f} M rays/s ({threads} thread{'s' if threads > 1 else ''}), "
                  f"{rate / embree:.2f}x embreex")


if __name__ == "__main__":
    sys.exit(main())
