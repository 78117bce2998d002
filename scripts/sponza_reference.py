"""Cycles references of a few Sponza objects, by make_scenes.py's own reference bake.

    python3 scripts/sponza_reference.py SPONZA.blend OUT_DIR --objects sponza_050,sponza_039 [--samples 1024] [--seed 1]

SPONZA.blend is `../shared/scenes/sponza/build.py OUT --lightmap-uv`'s (its "Lightmap" layer
is the one Cycles bakes and the .glb's TEXCOORD_1). make_scenes.py bakes every diffuse mesh;
here only the named objects are baked, 128×128 like the reference scenes.
"""
import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(ROOT), "shared", "reference"))
import make_scenes  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("blend")
    ap.add_argument("out")
    ap.add_argument("--objects", required=True, help="comma-separated object names")
    ap.add_argument("--samples", type=int, default=1024)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--res", type=int, default=128)
    a = ap.parse_args()
    wanted = set(a.objects.split(","))
    diffuse = make_scenes.is_diffuse
    make_scenes.is_diffuse = lambda o: o.name in wanted and diffuse(o)
    make_scenes.reference(os.path.abspath(a.blend), os.path.abspath(a.out), a.samples, a.res, a.seed)


if __name__ == "__main__":
    main()
