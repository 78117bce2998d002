"""A screenshot of a baked .glb in the web viewer (headless Chromium), for the README and for
looking at a bake: serves the viewer and the model from a temporary folder and drives
web/test/probe_viewer.mjs.

    python3 scripts/viewer_screenshot.py OUT.glb shot.png [--camera x,y,z --target x,y,z]
                                         [--fov 70] [--exposure 1] [--size 1280x720]

Needs node, web/node_modules (cd web && npm install) and Debian's chromium.
"""
import argparse
import http.server
import json
import os
import subprocess
import sys
import tempfile
import threading

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model")
    ap.add_argument("png")
    ap.add_argument("--camera")
    ap.add_argument("--target")
    ap.add_argument("--fov", type=float)
    ap.add_argument("--exposure", type=float)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--extra", default="", help="more URL parameters, e.g. 'shading=standard'")
    a = ap.parse_args()
    w, h = (int(x) for x in a.size.split("x"))
    with tempfile.TemporaryDirectory(prefix="photonbake-shot-") as tmp:
        os.symlink(os.path.join(ROOT, "web"), os.path.join(tmp, "web"))
        os.symlink(os.path.abspath(a.model), os.path.join(tmp, "model.glb"))
        handler = lambda *args: http.server.SimpleHTTPRequestHandler(*args, directory=tmp)  # noqa: E731
        http.server.SimpleHTTPRequestHandler.log_message = lambda *args: None
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        params = ["model=../model.glb"]
        for key in ("camera", "target", "fov", "exposure"):
            if getattr(a, key) is not None:
                params.append(f"{key}={getattr(a, key)}")
        if a.extra:
            params.append(a.extra)
        plan = {"base": f"http://127.0.0.1:{server.server_port}", "viewport": [w, h], "timeout_ms": 180000,
                "runs": [{"path": "/web/?" + "&".join(params), "probes": [], "screenshot": os.path.abspath(a.png)}]}
        plan_file, out_file = os.path.join(tmp, "plan.json"), os.path.join(tmp, "out.json")
        with open(plan_file, "w") as f:
            json.dump(plan, f)
        proc = subprocess.run(["node", os.path.join(ROOT, "web", "test", "probe_viewer.mjs"), plan_file, out_file],
                              cwd=os.path.join(ROOT, "web"))
        server.shutdown()
        if os.path.exists(out_file):
            with open(out_file) as f:
                run = json.load(f)["runs"][0]
            print("HUD:", run.get("hud"))
            for m in run.get("console", []):
                print("console:", m)
        sys.exit(proc.returncode)


if __name__ == "__main__":
    main()
