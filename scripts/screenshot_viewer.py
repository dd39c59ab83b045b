"""A screenshot of the real rerun viewer on one episode: the rerun web viewer served on localhost, opened
in headless Chromium (WebGL on SwiftShader, the CPU), captured through the DevTools protocol once the
viewer has read the whole file, then scaled and palette-quantized to stay small for the README.

"Read the whole file": the recording's blueprint makes the time cursor follow the newest data read, so
the view (camera image, robot, time series) keeps changing while the viewer is still reading; the shot
is taken once `--settled` captures in a row, `--settle` seconds apart, look alike. On the CPU the web
viewer reads an episode of a minute in minutes: record a short one for the shot.

    python scripts/screenshot_viewer.py results/runs/latest/<episode-id> --out docs/viewer.png

Needs Debian's chromium (scripts/install_system_deps.sh --viewer) and the venv's rerun CLI.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness.inspect.viewer import recordings_of, rerun_executable  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_http(url: str, timeout_s: float) -> str:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                return r.read().decode()
        except OSError:
            time.sleep(0.5)
    raise TimeoutError(f"nothing answered at {url} within {timeout_s:.0f} s")


async def capture(ws_url: str, settle_s: float, settled: int, timeout_s: float, width: int, height: int) -> bytes:
    """PNG bytes of the page, taken once `settled` captures in a row, each `settle_s` after the one
    before, look like it and the page is no longer the loading screen (or at timeout_s)."""
    import websockets
    from PIL import Image, ImageChops, ImageStat

    async with websockets.connect(ws_url, max_size=64 * 2**20) as ws:
        n = 0

        async def call(method: str, **params):
            nonlocal n
            n += 1
            await ws.send(json.dumps({"id": n, "method": method, "params": params}))
            while True:
                msg = json.loads(await ws.recv())
                if msg.get("id") == n:
                    return msg.get("result", {})

        await call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False)
        t0, last, alike = time.monotonic(), None, 0
        while True:
            await asyncio.sleep(settle_s)
            png = base64.b64decode((await call("Page.captureScreenshot", format="png"))["data"])
            img = Image.open(io.BytesIO(png)).convert("RGB")
            busy = ImageStat.Stat(img.convert("L")).stddev[0] > 25  # the loading screen is nearly flat
            same = last is not None and ImageStat.Stat(ImageChops.difference(img, last).convert("L")).mean[0] < 1
            alike = alike + 1 if (busy and same) else 0
            print(f"  {time.monotonic() - t0:5.0f} s: contrast {'yes' if busy else 'no'}, unchanged {alike} of {settled}",
                  flush=True)
            if alike >= settled:
                return png
            if time.monotonic() - t0 > timeout_s:
                raise TimeoutError(f"the viewer was still changing after {timeout_s:.0f} s; pass a longer --timeout")
            last = img


def _stop_group(p: subprocess.Popen) -> None:
    """Terminate the process group p leads (p was started with start_new_session), then kill it."""
    for sig, wait_s in ((signal.SIGTERM, 10), (signal.SIGKILL, 5)):
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:
            return
        try:
            p.wait(timeout=wait_s)
            return
        except subprocess.TimeoutExpired:
            continue


def shrink(png: bytes, out: Path, width: int, colors: int) -> None:
    from PIL import Image

    img = Image.open(io.BytesIO(png)).convert("RGB")
    img = img.resize((width, round(img.height * width / img.width)), Image.LANCZOS)
    img.quantize(colors=colors, method=Image.Quantize.MEDIANCUT).save(out, optimize=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("target", type=Path, help="an episode folder with episode.rrd, or an .rrd")
    ap.add_argument("--out", type=Path, default=Path("docs/viewer.png"))
    ap.add_argument("--size", default="1600x1000", help="browser window, WxH")
    ap.add_argument("--width", type=int, default=1100, help="width of the saved image, px")
    ap.add_argument("--colors", type=int, default=96, help="palette size of the saved PNG")
    ap.add_argument("--settle", type=float, default=15.0, help="seconds between captures")
    ap.add_argument("--settled", type=int, default=3, help="captures in a row that must look alike")
    ap.add_argument("--timeout", type=float, default=1200.0, help="give up waiting for the viewer after this, s")
    a = ap.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if not chromium:
        print("screenshot_viewer: no chromium; run scripts/install_system_deps.sh --viewer", file=sys.stderr)
        return 2
    rrd = recordings_of(a.target)[0]
    w, h = (int(x) for x in a.size.split("x"))
    web_port, grpc_port, cdp_port = free_port(), free_port(), free_port()
    procs: list[subprocess.Popen] = []
    with tempfile.TemporaryDirectory(prefix="hsb-shot-") as profile:
        try:
            procs.append(subprocess.Popen(
                [rerun_executable(), "--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(web_port),
                 "--port", str(grpc_port), str(rrd)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                start_new_session=True))  # its own group: the venv's `rerun` is a wrapper that starts the viewer
            wait_http(f"http://127.0.0.1:{web_port}/", 60)
            data = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
            url = f"http://127.0.0.1:{web_port}/?url={data}"
            procs.append(subprocess.Popen(
                [chromium, "--headless=new", "--no-sandbox", f"--user-data-dir={profile}",
                 f"--remote-debugging-port={cdp_port}", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--ignore-gpu-blocklist", f"--window-size={w},{h}", "--hide-scrollbars", url],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
            pages = json.loads(wait_http(f"http://127.0.0.1:{cdp_port}/json", 60))
            ws_url = next(p["webSocketDebuggerUrl"] for p in pages if p.get("type") == "page")
            png = asyncio.run(capture(ws_url, a.settle, a.settled, a.timeout, w, h))
        except TimeoutError as exc:
            print(f"screenshot_viewer: {exc}", file=sys.stderr)
            return 1
        finally:
            for p in reversed(procs):  # only the process groups this script started, children included
                _stop_group(p)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    raw = a.out.with_suffix(".full.png")
    raw.write_bytes(png)
    shrink(png, a.out, a.width, a.colors)
    raw.unlink()
    print(f"{a.out}: {a.out.stat().st_size / 1024:.0f} KB ({rrd})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
