#!/usr/bin/env python3
"""Render an .rrd in Rerun's web viewer in headless Chromium and save screenshots (a developer tool).

To look at what a recording and its shipped blueprint really show, on a machine without a display::

    apt-get install chromium                                   # once
    npm install --prefix ~/.cache/exort-render playwright-core # once
    .venv/bin/python scripts/render_rrd.py x.rrd -o /tmp/shot.png [--click 700,60 --click 900,60]

The viewer (the ``rerun`` executable of this Python's environment, built with the web viewer) serves the
file on 127.0.0.1 only, on free ports; Chromium renders it with WebGL on SwiftShader (software, slow:
allow a minute on a loaded machine). The first screenshot is taken once the viewer has had ``--wait``
seconds and drawn a frame; each ``--click X,Y`` (page pixels, e.g. a tab of the blueprint) is followed by another
screenshot, ``<out>-1.png``, ``<out>-2.png``, ... Nothing here is part of the test suite.
"""

from __future__ import annotations

import argparse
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
from urllib.parse import quote

NODE_MODULES = Path.home() / ".cache" / "exort-render" / "node_modules"

SCRIPT = r"""
const { chromium } = require('playwright-core');
const cfg = JSON.parse(process.argv[2]);
(async () => {
  const browser = await chromium.launch({
    executablePath: cfg.chromium, headless: true,
    args: ['--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist', '--no-sandbox'],
  });
  const page = await browser.newPage({ viewport: { width: cfg.width, height: cfg.height } });
  page.on('console', (m) => { if (m.type() === 'error') console.error('viewer:', m.text()); });
  // software WebGL: the first frames (shader compilation) can take a minute on a loaded machine, and a
  // screenshot waits for a frame; try until one comes, then wait once more for the data to settle
  const shot = async (path) => {
    const deadline = Date.now() + cfg.frame_timeout_ms;
    for (;;) {
      try { await page.screenshot({ path, timeout: 20000 }); return; }
      catch (e) { if (Date.now() > deadline) throw e; }
    }
  };
  await page.goto(cfg.url);
  await page.waitForTimeout(cfg.wait_ms);
  await shot(cfg.shots[0]);
  await page.waitForTimeout(cfg.click_wait_ms);
  await shot(cfg.shots[0]);
  for (let i = 0; i < cfg.clicks.length; i++) {
    await page.mouse.click(cfg.clicks[i][0], cfg.clicks[i][1]);
    await page.waitForTimeout(cfg.click_wait_ms);
    await shot(cfg.shots[i + 1]);
  }
  await browser.close();
})().catch((e) => { console.error(e); process.exit(1); });
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_listening(port: int, proc: subprocess.Popen[bytes], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"the rerun viewer exited (code {proc.returncode}) before it served the file")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.2)
    raise SystemExit(f"the rerun web viewer did not listen on 127.0.0.1:{port} within {timeout_s:g} s")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rrd", type=Path)
    ap.add_argument("-o", "--out", type=Path, default=Path("rrd.png"), help="first screenshot (PNG)")
    ap.add_argument("--size", default="1280x800", help="viewport WIDTHxHEIGHT (default 1280x800)")
    ap.add_argument("--wait", type=float, default=40.0, help="seconds before the first screenshot (default 40)")
    ap.add_argument("--click", action="append", default=[], metavar="X,Y",
                    help="click at page pixel X,Y, then screenshot again (repeatable)")
    ap.add_argument("--node-modules", type=Path, default=NODE_MODULES,
                    help=f"with playwright-core (default {NODE_MODULES})")
    args = ap.parse_args()

    if not args.rrd.is_file():
        raise SystemExit(f"{args.rrd}: no such file")
    rerun = Path(sys.executable).parent / "rerun"
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    node = shutil.which("node")
    if not rerun.is_file() or browser is None or node is None:
        raise SystemExit("needs the venv's rerun, chromium (apt-get install chromium) and node")
    if not (args.node_modules / "playwright-core").is_dir():
        raise SystemExit(f"no playwright-core in {args.node_modules}: "
                         f"npm install --prefix {args.node_modules.parent} playwright-core")
    width, height = (int(v) for v in args.size.split("x"))
    clicks = [[int(v) for v in c.split(",")] for c in args.click]
    stem = args.out.with_suffix("")
    shots = [str(args.out)] + [f"{stem}-{i}.png" for i in range(1, len(clicks) + 1)]

    web_port, grpc_port = free_port(), free_port()
    viewer = subprocess.Popen(
        [str(rerun), str(args.rrd), "--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(web_port),
         "--port", str(grpc_port)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={**os.environ, "BROWSER": "true"},
        start_new_session=True,  # the entry point is a wrapper that starts the viewer binary: stop both
    )
    try:
        wait_listening(web_port, viewer, 60.0)
        wait_listening(grpc_port, viewer, 60.0)
        source = quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
        cfg = {
            "chromium": browser, "url": f"http://127.0.0.1:{web_port}/?url={source}&renderer=webgl",
            "width": width, "height": height, "wait_ms": int(args.wait * 1000), "click_wait_ms": 8000,
            "frame_timeout_ms": 300_000,
            "clicks": clicks, "shots": shots,
        }
        with tempfile.NamedTemporaryFile("w", suffix=".js", delete=False) as f:
            f.write(SCRIPT)
        env = {**os.environ, "NODE_PATH": str(args.node_modules)}
        done = subprocess.run([node, f.name, json.dumps(cfg)], env=env, check=False)
        os.unlink(f.name)
        if done.returncode:
            return done.returncode
    finally:
        os.killpg(viewer.pid, signal.SIGTERM)
        viewer.wait(10)
    print("\n".join(shots))
    return 0


if __name__ == "__main__":
    sys.exit(main())
