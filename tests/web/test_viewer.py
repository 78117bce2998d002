"""Headless-browser test of the web viewer (web/index.html + web/viewer.js).

    python3 -m pytest tests/web -s -q        (or: python3 tests/web/test_viewer.py)

Needs: node, `cd web && npm install` (three, playwright-core, gltf-validator)
and Debian's chromium at /usr/bin/chromium (or $CHROMIUM).

What it does:
  * writes the synthetic scene (tests/web/make_test_glb.py) to
    tests/web/out/test_lightmap.glb, or uses $PHOTONBAKE_WEB_GLB,
  * runs the Khronos glTF-Validator on it (web/validate.mjs): 0 errors,
  * serves the repo root on a free 127.0.0.1 port,
  * drives Chromium through web/test/probe_viewer.mjs: loads the viewer with
    ?linear=1, looks at probe points head-on and from the default view, reads
    the rendered linear colour (float render target; also the 8-bit linear
    canvas for a few points) and fails on any console error or page error,
  * compares each probe with base colour x V computed from the glb itself
    (gltf_probe.expected_color) at the point actually seen through the
    probed pixel: within 5 % per channel.

Probing a real bake, e.g. later the cornell_mesh export:
    PHOTONBAKE_WEB_GLB=out/cornell_mesh.glb PHOTONBAKE_WEB_NODES=Room,TallBox \
        python3 -m pytest tests/web -s -q
picks the centroids of the largest triangles of each named node (camera on
the front side at PHOTONBAKE_WEB_PROBE_DIST, default 15 % of the scene
diagonal, or closer when other geometry is in the way); probes whose pixel
shows another object are reported and skipped.
$PHOTONBAKE_WEB_SCREENSHOT=path also saves a screenshot of the default view.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import shutil
import subprocess
import sys
import threading

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
WEB = os.path.join(ROOT, "web")
OUT = os.path.join(HERE, "out")
sys.path.insert(0, HERE)

import gltf_probe  # noqa: E402
import make_test_glb  # noqa: E402

REL_TOL = 0.05        # 5 % per channel
ABS_TOL = 1e-3        # floor for channels that are nearly black
CANVAS_ABS_TOL = 1.5 / 255  # 8-bit read-back

SYNTHETIC_PROBES = [  # (node, world point) on the synthetic scene
    ("Floor", (0.0, 0.0, 0.0)),
    ("Floor", (0.5, 0.0, 0.4)),
    ("Floor", (-0.6, 0.0, -0.5)),
    ("BackWall", (0.0, 1.0, -1.0)),
    ("BackWall", (0.6, 1.5, -1.0)),
    ("BackWall", (-0.4, 0.4, -1.0)),
    ("LeftWall", (-1.0, 1.0, 0.0)),
    ("LeftWall", (-1.0, 1.5, 0.5)),
    ("LeftWall", (-1.0, 0.5, -0.6)),
]


def _require(cond, msg):
    if not cond:
        pytest.fail(msg, pytrace=False)


# ------------------------------------------------------------------ fixtures

@pytest.fixture(scope="module")
def glb_path():
    path = os.environ.get("PHOTONBAKE_WEB_GLB")
    if path:
        path = os.path.abspath(path)
        _require(os.path.isfile(path), f"$PHOTONBAKE_WEB_GLB={path} does not exist")
        _require(os.path.commonpath([path, ROOT]) == ROOT, "the glb must lie inside the repo (it is served from there)")
        return path
    path = os.path.join(OUT, "test_lightmap.glb")
    make_test_glb.build(path)
    return path


@pytest.fixture(scope="module")
def node_bin():
    node = shutil.which("node")
    _require(node is not None, "node is not installed")
    for pkg in ("three", "playwright-core", "gltf-validator"):
        _require(os.path.isdir(os.path.join(WEB, "node_modules", pkg)),
                 f"web/node_modules/{pkg} missing: run `cd web && npm install`")
    return node


@pytest.fixture(scope="module")
def server():
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=ROOT))
    t = threading.Thread(target=httpd.serve_forever, daemon=True)
    t.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}"
    finally:
        httpd.shutdown()
        httpd.server_close()


def _probe_points(gl, glb_path):
    """[(node, point, normal)] to probe."""
    nodes = os.environ.get("PHOTONBAKE_WEB_NODES")
    if not nodes and not os.environ.get("PHOTONBAKE_WEB_GLB"):
        out = []
        for node, p in SYNTHETIC_PROBES:
            hit = gltf_probe.locate(gl, node, p)
            out.append((node, np.array(p, float), hit.world_normal))
        return out
    names = [n.strip() for n in nodes.split(",")] if nodes else [
        n["name"] for n in gl.json["nodes"] if "mesh" in n and "name" in n
        and gl.json["meshes"][n["mesh"]]["primitives"][0].get("material") in gltf_probe.lightmap_materials(gl)]
    per_node = int(os.environ.get("PHOTONBAKE_WEB_PROBES_PER_NODE", "4"))
    out = []
    for name in names:
        for c, n, _ in gltf_probe.triangle_centroids(gl, name)[:per_node]:
            out.append((name, c, n))
    return out


def _scene_diagonal(gl):
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for i, n in enumerate(gl.json["nodes"]):
        if "mesh" in n and n.get("name"):
            for _, _, _, w in gltf_probe.world_triangles(gl, n["name"]):
                lo, hi = np.minimum(lo, w.min(0)), np.maximum(hi, w.max(0))
    return float(np.linalg.norm(hi - lo))


def _head_on_camera(gl, point, normal, dist):
    """Camera on the front side of the surface, looking straight at it, kept
    in front of any other geometry along the normal."""
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    free = gltf_probe.first_hit_distance(gl, point + normal * 1e-4, normal)
    dist = min(dist, 0.6 * free)
    up = np.array([0.0, 0.0, -1.0]) if abs(normal[1]) > 0.9 else np.array([0.0, 1.0, 0.0])
    return {"position": (point + normal * dist).tolist(), "target": list(map(float, point)), "up": up.tolist()}


@pytest.fixture(scope="module")
def browser_run(glb_path, node_bin, server):
    gl = gltf_probe.load_glb(glb_path)
    model = "../" + os.path.relpath(glb_path, ROOT).replace(os.sep, "/")
    points = _probe_points(gl, glb_path)
    dist = float(os.environ.get("PHOTONBAKE_WEB_PROBE_DIST", 0.15 * _scene_diagonal(gl)))
    head_on = [{"id": f"{node}@{np.round(p, 3).tolist()}", "node": node, "point": p.tolist(),
                "camera": _head_on_camera(gl, p, n, dist)} for node, p, n in points]
    overview = [{"id": f"{node}@{np.round(p, 3).tolist()}", "node": node, "point": p.tolist()}
                for node, p, n in points]
    canvas = [dict(h, source="canvas") for h in head_on[::3]]
    runs = [
        {"name": "overview", "path": f"/web/?model={model}&linear=1", "probes": overview},
        {"name": "head-on", "path": f"/web/?model={model}&linear=1", "probes": head_on},
        {"name": "canvas", "path": f"/web/?model={model}&linear=1", "probes": canvas},
        {"name": "standard", "path": f"/web/?model={model}&linear=1&shading=standard", "probes": head_on[:3]},
        {"name": "screenshot", "path": f"/web/?model={model}",
         "screenshot": os.path.abspath(os.environ.get("PHOTONBAKE_WEB_SCREENSHOT",
                                                      os.path.join(OUT, "viewer-screenshot.png")))},
    ]
    os.makedirs(OUT, exist_ok=True)
    plan_file, res_file = os.path.join(OUT, "plan.json"), os.path.join(OUT, "results.json")
    with open(plan_file, "w") as f:
        json.dump({"base": server, "viewport": [800, 600], "timeout_ms": 30000, "runs": runs}, f, indent=1)
    if os.path.exists(res_file):
        os.remove(res_file)
    proc = subprocess.run([node_bin, os.path.join(WEB, "test", "probe_viewer.mjs"), plan_file, res_file],
                          cwd=WEB, capture_output=True, text=True, timeout=120)
    print(proc.stdout, end="")
    print(proc.stderr, end="", file=sys.stderr)
    _require(os.path.exists(res_file), f"browser driver wrote no results (rc {proc.returncode}):\n{proc.stderr}")
    with open(res_file) as f:
        res = json.load(f)
    by_name = {}
    for spec, got in zip(runs, res["runs"]):
        for p_spec, p_got in zip(spec.get("probes", []), got["probes"]):
            p_got["node"] = p_spec["node"]
        by_name[spec["name"]] = got
    return {"gl": gl, "glb": glb_path, "rc": proc.returncode, "runs": by_name, "browser": res.get("browser")}


# ------------------------------------------------------------------ checks

def _compare(run, gl, label, abs_tol, strict, skip_over_one=False):
    """Compare probes with the expected colour at the point actually hit."""
    rows, bad, skipped = [], [], []
    for p in run["probes"]:
        hit = p.get("hit")
        if p.get("rgb") is None or hit is None or p["node"] not in hit["nodes"]:
            seen = hit["nodes"] if hit else "nothing"
            skipped.append(f"{p['id']}: pixel {p['pixel']} shows {seen}")
            continue
        exp = gltf_probe.expected_color(gl, p["node"], hit["point"], max_distance=1e-3)
        e, g = exp["rgb"], np.array(p["rgb"])
        if skip_over_one and (e > 1.0 - 2 / 255).any():
            skipped.append(f"{p['id']}: expected {np.round(e, 4).tolist()} clips on an 8-bit canvas")
            continue
        ok = bool(np.all(np.abs(g - e) <= REL_TOL * np.abs(e) + abs_tol))
        rel = (g - e) / np.maximum(np.abs(e), 1e-6)
        rows.append(f"  {'ok  ' if ok else 'FAIL'} {p['id']:<32} got {np.round(g, 4).tolist()!s:<28} "
                    f"expected {np.round(e, 4).tolist()!s:<28} rel.err {np.round(rel * 100, 2).tolist()} %"
                    f"  (V {np.round(exp['V'], 3).tolist()}, base {np.round(exp['base'], 3).tolist()}, "
                    f"uv1 {np.round(exp['uv_lightmap'], 3).tolist()})")
        if not ok:
            bad.append(p["id"])
    print(f"\n[{label}] {len(rows)} probes compared, {len(skipped)} skipped")
    print("\n".join(rows))
    for s in skipped:
        print(f"  skipped {s}")
    if strict:
        _require(not skipped, f"[{label}] probes not showing their surface: {skipped}")
    _require(rows, f"[{label}] no probe could be compared")
    _require(not bad, f"[{label}] probes off by more than {REL_TOL:.0%}: {bad}")


def _strict():
    return not os.environ.get("PHOTONBAKE_WEB_GLB")


def test_validator(glb_path, node_bin):
    proc = subprocess.run([node_bin, os.path.join(WEB, "validate.mjs"), glb_path, "--json"],
                          cwd=WEB, capture_output=True, text=True, timeout=60)
    _require(proc.stdout.strip(), f"validator printed nothing: {proc.stderr}")
    report = json.loads(proc.stdout)
    issues = report["issues"]
    sev = {0: "error", 1: "warning", 2: "info", 3: "hint"}
    print(f"\n[validator] {report['validatorVersion']}: errors {issues['numErrors']}, warnings "
          f"{issues['numWarnings']}, infos {issues['numInfos']}, hints {issues['numHints']}")
    for m in issues["messages"]:
        print(f"  [{sev[m['severity']]}] {m['code']} {m.get('pointer', '')}: {m['message']}")
    _require(issues["numErrors"] == 0 and proc.returncode == 0, "glTF-Validator reported errors")
    moz = [m for m in issues["messages"] if m["code"] == "UNSUPPORTED_EXTENSION" and "MOZ_lightmap" in m["message"]]
    _require(moz and all(m["severity"] > 0 for m in moz), "expected a non-error UNSUPPORTED_EXTENSION for MOZ_lightmap")


def test_no_console_or_page_errors(browser_run):
    for name, run in browser_run["runs"].items():
        other = [c for c in run["console"] if c["type"] in ("warning", "error") and "GPU stall due to ReadPixels" not in c["text"]]
        print(f"\n[{name}] {run['path']}  webgl: {run.get('webgl')}")
        for c in other:
            print(f"  console.{c['type']}: {c['text']}")
        for a in run.get("abortedAfterResponse", []):
            print(f"  note: reported aborted after a good response (not an error): {a}")
        _require(not run["errors"], f"[{name}] errors in the page: {run['errors']}")
    _require(browser_run["rc"] == 0, f"browser driver exited with {browser_run['rc']}")


def test_hud_counts_lightmapped_materials(browser_run):
    gl = browser_run["gl"]
    used = {p.get("material") for m in gl.json["meshes"] for p in m["primitives"]}
    expected = len([i for i in gltf_probe.lightmap_materials(gl) if i in used])
    run = browser_run["runs"]["overview"]
    print(f"\n[hud]\n{run.get('hud')}")
    _require(run.get("info", {}).get("lightmapped") == expected,
             f"viewer found {run.get('info', {}).get('lightmapped')} MOZ_lightmap materials, glb has {expected}")
    _require(f"MOZ_lightmap: {expected} of" in run.get("hud", ""), "HUD does not list the MOZ_lightmap count")


def test_head_on_probes(browser_run):
    _compare(browser_run["runs"]["head-on"], browser_run["gl"], "head-on, float target", ABS_TOL, _strict())


def test_overview_probes(browser_run):
    _compare(browser_run["runs"]["overview"], browser_run["gl"], "default view, float target", ABS_TOL, _strict())


def test_linear_canvas_probes(browser_run):
    _compare(browser_run["runs"]["canvas"], browser_run["gl"], "head-on, 8-bit linear canvas",
             CANVAS_ABS_TOL, False, skip_over_one=True)


def test_standard_material_energy_loss_is_small(browser_run):
    """Informational: with MeshStandardMaterial (metalness 0, roughness 1)
    three.js r187 removes the specular lobe's energy from the diffuse part."""
    gl = browser_run["gl"]
    run = browser_run["runs"]["standard"]
    print("\n[shading=standard] ratio rendered / (base x V):")
    for p in run["probes"]:
        if not p.get("hit") or p["node"] not in p["hit"]["nodes"]:
            continue
        e = gltf_probe.expected_color(gl, p["node"], p["hit"]["point"])["rgb"]
        mat = gl.json["materials"][gltf_probe.locate(gl, p["node"], p["hit"]["point"]).material]
        print(f"  {p['id']:<32} {np.round(np.array(p['rgb']) / e, 4).tolist()}  "
              f"(metallicFactor {mat.get('pbrMetallicRoughness', {}).get('metallicFactor', 1.0)})")


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-s", "-q"]))
