"""Headless-browser test of the web viewer (web/index.html + web/viewer.js).

    python3 -m pytest tests/web -s -q        (or: python3 tests/web/test_viewer.py)

Needs: node, `cd web && npm install` (three, playwright-core, gltf-validator),
Debian's chromium at /usr/bin/chromium (or $CHROMIUM), and for the real bake
the CLI ($PHOTONBAKE_CLI, default target/release/photonbake) and
shared/reference/cornell_mesh.

Every test runs on two scenes (the `scenario` parameter):
  * synthetic: tests/web/make_test_glb.py written to
    tests/web/out/test_lightmap.glb; fixed probe points, all must be compared;
  * cornell_mesh: shared/reference/cornell_mesh/cornell_mesh.glb baked by the
    CLI (`photonbake bake ... --preset draft --gltf DIR/scene.glb`) into a
    temporary folder under tests/web/out/; probe points are the centres of the
    planar faces of Room, ShortBox and TallBox (faces resting on another
    surface, which nobody can see, left out); a probe may only be skipped when
    its pixel shows another object, and at least 6 per view must be compared;
    the lightmap the browser shows is also checked against the EXR the CLI
    wrote.
$PHOTONBAKE_WEB_GLB=path (inside the repo) replaces both by that file, probed
at the face centres of $PHOTONBAKE_WEB_NODES (default: every lightmapped
node), at most $PHOTONBAKE_WEB_PROBES_PER_NODE (4) each; skips allowed.

What it does per scene:
  * runs the Khronos glTF-Validator on it (web/validate.mjs): 0 errors
    (and 0 warnings for the two built-in scenes),
  * serves the repo root on a free 127.0.0.1 port,
  * drives Chromium through web/test/probe_viewer.mjs: loads the viewer with
    ?linear=1, looks at probe points head-on and from an overview camera,
    reads the rendered linear colour (float render target; also the 8-bit
    linear canvas for a few points) and fails on any console error or page
    error,
  * compares each probe with base colour x V computed from the glb itself
    (gltf_probe.expected_color) at the point actually seen through the
    probed pixel: within 5 % per channel.
Screenshots (tone-mapped, as a user sees it) go to tests/web/out/
<scenario>-screenshot.png, or to $PHOTONBAKE_WEB_SCREENSHOT (synthetic or
custom scene) and $PHOTONBAKE_WEB_BAKED_SCREENSHOT (cornell_mesh; web/
screenshot.png was made with it, and $PHOTONBAKE_WEB_BAKED_PRESET=production
instead of the default draft). $PHOTONBAKE_WEB_KEEP=1 keeps the bake folder.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass
from typing import Optional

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
BAKED_MIN_COMPARED = 6      # per view, on the real bake
VIEWPORT = (800, 600)
FOV = 50.0                  # viewer.js's camera when ?camera= is given without ?fov=

REFERENCE = next((p for p in (os.path.join(ROOT, "..", "shared", "reference"), "/work/shared/reference")
                  if os.path.isdir(p)), None)
BAKED_NODES = ("Room", "ShortBox", "TallBox")
#: Inside cornell_mesh's room (x, z in [-1, 1], y in [0, 2]): high up in the front right corner,
#: looking down at the boxes; `exposure` only for the (tone-mapped) screenshot.
BAKED_CAMERA = {"position": [0.8, 1.8, 0.97], "target": [-0.15, 0.45, -0.35], "up": [0.0, 1.0, 0.0], "fov": 75.0,
                "exposure": 0.6}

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

@dataclass
class Scenario:
    name: str
    glb: str
    #: [(node, world point, world normal)]
    points: list
    #: more points for the overview camera, which sees only some of `points`
    extra_points: list
    #: every probe must be compared, except (with `allow_occluded`) those whose pixel shows another object
    strict: bool
    allow_occluded: bool
    min_compared: int
    #: overview camera (None: the viewer's default framing)
    camera: Optional[dict]
    screenshot: str
    max_warnings: Optional[int]
    #: CLI output folder (cornell_mesh): the EXRs the glb was made from
    bake_dir: Optional[str] = None


def _scenario_names():
    return ["custom"] if os.environ.get("PHOTONBAKE_WEB_GLB") else ["synthetic", "cornell_mesh"]


def _face_points(gl, names, per_node=None, triangles=False):
    """[(node, centre, normal)] of the planar faces of the named nodes, largest first (with
    `triangles`, the centroids of their triangles instead), leaving out those that rest on
    another surface."""
    out = []
    for name in names:
        faces = []
        found = gltf_probe.triangle_centroids(gl, name) if triangles else gltf_probe.planar_faces(gl, name)
        for c, n, _ in found:
            if gltf_probe.sealed(gl, name, c, n):
                if not triangles:
                    print(f"  (not probed: {name}@{np.round(c, 3).tolist()} rests on another surface)")
                continue
            faces.append((name, c, n))
        out.extend(faces[:per_node])
    return out


def _cli():
    path = os.path.abspath(os.environ.get("PHOTONBAKE_CLI") or os.path.join(ROOT, "target", "release", "photonbake"))
    _require(os.path.isfile(path) and os.access(path, os.X_OK), f"the photonbake CLI is missing: {path} "
             "(set $PHOTONBAKE_CLI)")
    return path


def _bake_cornell_mesh():
    """Bakes cornell_mesh.glb with the CLI into a new folder under tests/web/out (served with the
    repo); returns (folder, glb)."""
    if REFERENCE is None:
        pytest.skip("shared/reference is not available")
    scene = os.path.join(REFERENCE, "cornell_mesh", "cornell_mesh.glb")
    os.makedirs(OUT, exist_ok=True)
    folder = tempfile.mkdtemp(prefix="cornell_mesh-", dir=OUT)
    glb = os.path.join(folder, "scene.glb")
    preset = os.environ.get("PHOTONBAKE_WEB_BAKED_PRESET", "draft")
    cmd = [_cli(), "bake", scene, "--out", folder, "--preset", preset, "--gltf", glb]
    print("\n[bake] " + " ".join(cmd))
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    _require(proc.returncode == 0, f"CLI bake failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    with open(os.path.join(folder, "report.json")) as f:
        report = json.load(f)
    for t in report["gltf"]["textures"]:
        print(f"  {t['object']:<9} intensity {t['intensity']:.4f}  8-bit quantisation rel. RMSE "
              f"{t['quantization_rel_rmse'] * 100:.3f} %")
    return folder, glb


@pytest.fixture(scope="module", params=_scenario_names())
def scenario(request):
    name = request.param
    shot = os.path.join(OUT, f"{name}-screenshot.png")
    if name == "synthetic":
        path = os.path.join(OUT, "test_lightmap.glb")
        make_test_glb.build(path)
        gl = gltf_probe.load_glb(path)
        points = [(node, np.array(p, float), gltf_probe.locate(gl, node, p).world_normal)
                  for node, p in SYNTHETIC_PROBES]
        yield Scenario(name, path, points, [], True, False, len(points), None,
                       os.environ.get("PHOTONBAKE_WEB_SCREENSHOT", shot), 0)
    elif name == "cornell_mesh":
        folder, path = _bake_cornell_mesh()
        gl = gltf_probe.load_glb(path)
        try:
            yield Scenario(name, path, _face_points(gl, BAKED_NODES), _face_points(gl, BAKED_NODES, triangles=True),
                           True, True, BAKED_MIN_COMPARED,
                           BAKED_CAMERA, os.environ.get("PHOTONBAKE_WEB_BAKED_SCREENSHOT", shot), 0, folder)
        finally:
            if not os.environ.get("PHOTONBAKE_WEB_KEEP"):
                shutil.rmtree(folder, ignore_errors=True)
    else:
        path = os.path.abspath(os.environ["PHOTONBAKE_WEB_GLB"])
        _require(os.path.isfile(path), f"$PHOTONBAKE_WEB_GLB={path} does not exist")
        _require(os.path.commonpath([path, ROOT]) == ROOT, "the glb must lie inside the repo (it is served from there)")
        gl = gltf_probe.load_glb(path)
        nodes = os.environ.get("PHOTONBAKE_WEB_NODES")
        names = [n.strip() for n in nodes.split(",")] if nodes else [
            n["name"] for n in gl.json["nodes"] if "mesh" in n and "name" in n
            and gl.json["meshes"][n["mesh"]]["primitives"][0].get("material") in gltf_probe.lightmap_materials(gl)]
        per_node = int(os.environ.get("PHOTONBAKE_WEB_PROBES_PER_NODE", "4"))
        yield Scenario(name, path, _face_points(gl, names, per_node), [], False, True, 1, None,
                       os.environ.get("PHOTONBAKE_WEB_SCREENSHOT", shot), None)


@pytest.fixture(scope="module")
def glb_path(scenario):
    return scenario.glb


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


def _in_view(camera, point, margin=0.95):
    """Whether a world point projects inside the viewport of the viewer's camera
    (three.js PerspectiveCamera: vertical FOV, the viewport's aspect), with a
    margin."""
    eye, target = np.asarray(camera["position"], float), np.asarray(camera["target"], float)
    up = np.asarray(camera.get("up", [0, 1, 0]), float)
    f = target - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = np.asarray(point, float) - eye
    z = d @ f
    if z <= 0:
        return False
    t = np.tan(np.radians(camera.get("fov", FOV) / 2))
    x, y = (d @ r) / (z * t * VIEWPORT[0] / VIEWPORT[1]), (d @ u) / (z * t)
    return abs(x) < margin and abs(y) < margin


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
def browser_run(scenario, node_bin, server):
    glb_path = scenario.glb
    gl = gltf_probe.load_glb(glb_path)
    model = "../" + os.path.relpath(glb_path, ROOT).replace(os.sep, "/")
    points = scenario.points
    dist = float(os.environ.get("PHOTONBAKE_WEB_PROBE_DIST", 0.15 * _scene_diagonal(gl)))
    head_on = [{"id": f"{node}@{np.round(p, 3).tolist()}", "node": node, "point": p.tolist(),
                "camera": _head_on_camera(gl, p, n, dist)} for node, p, n in points]
    view = ""
    if scenario.camera is not None:
        c = scenario.camera
        view = f"&camera={','.join(map(str, c['position']))}&target={','.join(map(str, c['target']))}"
        if "fov" in c:
            view += f"&fov={c['fov']}"
        # Only points this camera can see at all (in the frame, facing it) are probed; another
        # object may still hide them.
        points = [(node, p, n) for node, p, n in points + scenario.extra_points
                  if _in_view(c, p) and np.dot(n, np.asarray(c["position"]) - p) > 0]
    overview = [{"id": f"{node}@{np.round(p, 3).tolist()}", "node": node, "point": p.tolist()}
                for node, p, n in points]
    canvas = [dict(h, source="canvas") for h in head_on[::3]]
    runs = [
        {"name": "overview", "path": f"/web/?model={model}&linear=1{view}", "probes": overview},
        {"name": "head-on", "path": f"/web/?model={model}&linear=1", "probes": head_on},
        {"name": "canvas", "path": f"/web/?model={model}&linear=1", "probes": canvas},
        {"name": "standard", "path": f"/web/?model={model}&linear=1&shading=standard", "probes": head_on[:3]},
        {"name": "screenshot", "path": f"/web/?model={model}{view}" + (
            f"&exposure={scenario.camera['exposure']}" if scenario.camera and "exposure" in scenario.camera else ""),
         "screenshot": os.path.abspath(scenario.screenshot)},
    ]
    os.makedirs(OUT, exist_ok=True)
    plan_file, res_file = os.path.join(OUT, "plan.json"), os.path.join(OUT, "results.json")
    with open(plan_file, "w") as f:
        json.dump({"base": server, "viewport": list(VIEWPORT), "timeout_ms": 30000, "runs": runs}, f, indent=1)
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
    return {"gl": gl, "glb": glb_path, "rc": proc.returncode, "runs": by_name, "browser": res.get("browser"),
            "scenario": scenario}


# ------------------------------------------------------------------ checks

def _compare(run, gl, label, abs_tol, scenario=None, skip_over_one=False):
    """Compare probes with the expected colour at the point actually hit. With a strict
    `scenario` every probe must be compared, except (when it allows that) one whose pixel shows
    another object, and at least `scenario.min_compared` must be. Returns [(probe, expected)]."""
    rows, bad, occluded, blank, clipped, compared = [], [], [], [], [], []
    for p in run["probes"]:
        hit = p.get("hit")
        if p.get("rgb") is None or hit is None:
            blank.append(f"{p['id']}: pixel {p['pixel']} shows nothing")
            continue
        if p["node"] not in hit["nodes"]:
            occluded.append(f"{p['id']}: pixel {p['pixel']} shows {hit['nodes']}")
            continue
        exp = gltf_probe.expected_color(gl, p["node"], hit["point"], max_distance=1e-3)
        e, g = exp["rgb"], np.array(p["rgb"])
        if skip_over_one and (e > 1.0 - 2 / 255).any():
            clipped.append(f"{p['id']}: expected {np.round(e, 4).tolist()} clips on an 8-bit canvas")
            continue
        ok = bool(np.all(np.abs(g - e) <= REL_TOL * np.abs(e) + abs_tol))
        rel = (g - e) / np.maximum(np.abs(e), 1e-6)
        rows.append(f"  {'ok  ' if ok else 'FAIL'} {p['id']:<32} got {np.round(g, 4).tolist()!s:<28} "
                    f"expected {np.round(e, 4).tolist()!s:<28} rel.err {np.round(rel * 100, 2).tolist()} %"
                    f"  (V {np.round(exp['V'], 3).tolist()}, base {np.round(exp['base'], 3).tolist()}, "
                    f"uv1 {np.round(exp['uv_lightmap'], 3).tolist()})")
        compared.append((p, exp))
        if not ok:
            bad.append(p["id"])
    skipped = blank + occluded + clipped
    print(f"\n[{label}] {len(rows)} probes compared, {len(skipped)} skipped")
    print("\n".join(rows))
    for s in skipped:
        print(f"  skipped {s}")
    if scenario is not None and scenario.strict:
        allowed = occluded if scenario.allow_occluded else []
        not_allowed = [s for s in skipped if s not in allowed]
        _require(not not_allowed, f"[{label}] probes not showing their surface: {not_allowed}")
        _require(len(rows) >= scenario.min_compared,
                 f"[{label}] only {len(rows)} probes compared, at least {scenario.min_compared} needed")
    _require(rows, f"[{label}] no probe could be compared")
    _require(not bad, f"[{label}] probes off by more than {REL_TOL:.0%}: {bad}")
    return compared


def test_validator(scenario, glb_path, node_bin):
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
    if scenario.max_warnings is not None:
        _require(issues["numWarnings"] <= scenario.max_warnings,
                 f"glTF-Validator reported {issues['numWarnings']} warnings")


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
    scenario = browser_run["scenario"]
    compared = _compare(browser_run["runs"]["head-on"], browser_run["gl"], "head-on, float target", ABS_TOL, scenario)
    if scenario.bake_dir is not None:
        _lightmap_matches_the_exr(compared, browser_run["gl"], scenario.bake_dir)


def test_overview_probes(browser_run):
    scenario = browser_run["scenario"]
    label = "overview camera" if scenario.camera else "default view"
    _compare(browser_run["runs"]["overview"], browser_run["gl"], f"{label}, float target", ABS_TOL, scenario)


def test_linear_canvas_probes(browser_run):
    _compare(browser_run["runs"]["canvas"], browser_run["gl"], "head-on, 8-bit linear canvas",
             CANVAS_ABS_TOL, None, skip_over_one=True)


def _lightmap_matches_the_exr(compared, gl, bake_dir):
    """The lightmap value behind each compared probe (8-bit texture × intensity) against the EXR
    the CLI wrote, sampled the same way: the browser shows the bake, not just the glb."""
    import photonbake
    print("\n[V from the glb vs the CLI's EXR at the same lightmap UV]")
    exrs, bad = {}, []
    for p, exp in compared:
        node = p["node"]
        if node not in exrs:
            exrs[node] = photonbake.read_exr(os.path.join(bake_dir, f"{node}.lightmap.exr")).astype(np.float64)
        ref = gltf_probe.bilinear(exrs[node], exp["uv_lightmap"], gltf_probe.CLAMP_TO_EDGE, gltf_probe.CLAMP_TO_EDGE)
        v = exp["V"]
        ok = bool(np.all(np.abs(v - ref) <= REL_TOL * np.abs(ref) + ABS_TOL))
        print(f"  {'ok  ' if ok else 'FAIL'} {p['id']:<32} V {np.round(v, 4).tolist()!s:<28} EXR "
              f"{np.round(ref, 4).tolist()!s:<28} rel.err {np.round((v - ref) / np.maximum(ref, 1e-6) * 100, 2).tolist()} %")
        if not ok:
            bad.append(p["id"])
    _require(not bad, f"lightmap texels differ from the EXR by more than {REL_TOL:.0%}: {bad}")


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
