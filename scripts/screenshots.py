"""The getting-started page's pictures, made from the current code: a run built to fail (4.5 ms of
actuator latency on the panda's PD + gravity), its recording as `mocosim view --save` writes it, and
that recording as a user sees it in rerun's web viewer, photographed by headless Chromium.

    python scripts/screenshots.py [--wait 90]

Needs Chromium (`apt-get install -y chromium`) and Playwright (`pip install playwright`; the
`[shots]` extra). Writes docs/img/view_latency.png, docs/img/run_latency.txt (the run's verdict,
which docs/getting-started.md shows) and docs/img/screenshots.json: the SHA-256 of
what the pictures show (the view's code and the scenario), which tests/test_docs.py compares with
the files as they are, so a change to the view that leaves the pictures behind fails the tests.
On a loaded machine the viewer takes longer to fill its plots: give a larger --wait.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
IMG = ROOT / "docs" / "img"
SCENARIO = "scenarios/panda_pd_gravity.yaml"
SETS = ["latency.actuator=4.5ms", "latency.initial=first"]
# what the pictures depend on: the view's code and the run's scenario
SOURCES = ["pipeline/view.py", "pipeline/view_content.py", SCENARIO]


def digests() -> dict[str, str]:
    return {s: hashlib.sha256((ROOT / s).read_bytes()).hexdigest() for s in SOURCES}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _bin(name: str) -> str:
    here = Path(sys.executable).parent / name
    return str(here) if here.exists() else name


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wait", type=float, default=90.0, help="seconds to let the viewer fill its plots")
    args = ap.parse_args(argv)
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        print("needs Chromium: apt-get install -y chromium", file=sys.stderr)
        return 2
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("needs Playwright: pip install playwright (the [shots] extra)", file=sys.stderr)
        return 2
    IMG.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        sets = [x for s in SETS for x in ("--set", s)]
        run = subprocess.run([_bin("mocosim"), "run", SCENARIO, "-o", tmp, *sets], cwd=ROOT, capture_output=True,
                             text=True)
        log = run.stdout.strip().splitlines()[-1]
        verdict = run.stderr[run.stderr.index("validation of"):].replace(log, "logs/panda_pd_gravity-<time>.mcap")
        (IMG / "run_latency.txt").write_text(verdict)  # (the run's speed line left out: it varies)
        rrd = Path(tmp) / "run.rrd"
        subprocess.run([_bin("mocosim"), "view", log, "--save", str(rrd)], cwd=ROOT, check=True, capture_output=True)
        web, grpc = _free_port(), _free_port()
        server = subprocess.Popen([_bin("rerun"), "--serve-web", "--web-viewer-port", str(web), "--port", str(grpc),
                                   "--renderer", "webgl", str(rrd)], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, start_new_session=True, env={**os.environ, "BROWSER": "true"})
        try:
            time.sleep(5)
            url = (f"http://127.0.0.1:{web}?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A{grpc}%2Fproxy&renderer=webgl")
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=chromium, args=[
                    "--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                    "--ignore-gpu-blocklist"])
                page = browser.new_page(viewport={"width": 1600, "height": 1000})
                page.goto(url)
                time.sleep(args.wait)
                page.screenshot(path=str(IMG / "view_latency.png"), timeout=240000)
                browser.close()
        finally:
            os.killpg(server.pid, signal.SIGTERM)
            server.wait(timeout=30)
    (IMG / "screenshots.json").write_text(json.dumps({"sources": digests(), "scenario": SCENARIO, "set": SETS},
                                                     indent=1) + "\n")
    print(IMG / "view_latency.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
