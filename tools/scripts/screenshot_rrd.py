"""A screenshot of what a user sees in Rerun's web viewer for a recording.

    python tools/scripts/screenshot_rrd.py FILE.rrd OUT.png [--width 1600 --height 1000]

Serves FILE.rrd with ``rerun --serve-web`` on 127.0.0.1 (free ports, analytics off, in a
temporary config folder) and opens it in Debian's headless Chromium through selenium
and the system chromedriver (``apt install chromium chromium-driver``; ``pip install -e
'.[screenshot]'``): no browser is downloaded. Chromium may resolve no host but
127.0.0.1, so nothing leaves the machine (the map tab's tiles are not fetched). The
picture is taken once the viewer has drawn the recording and two frames a second apart
are the same, or at ``--timeout`` (then it says so), and saved as a palette PNG.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
# What the issue asks of a browser here: headless, no network but ours, nothing kept.
CHROMIUM_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    # WebGL on the CPU (SwiftShader): the viewer draws with WebGL 2 when there is no GPU.
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
)


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def _wait_http(url: str, deadline_s: float) -> None:
    """Until ``url`` answers, or the deadline passes (TimeoutError)."""
    while True:
        try:
            with urllib.request.urlopen(url, timeout=2.0):  # our own server, on 127.0.0.1
                return
        except (urllib.error.URLError, OSError):
            if time.monotonic() > deadline_s:
                raise TimeoutError(f"{url} did not answer") from None
            time.sleep(0.2)  # polling a server we started, with a deadline


@contextlib.contextmanager
def serving(rrd: Path, config_dir: Path) -> Iterator[str]:
    """``rerun --serve-web rrd`` on free 127.0.0.1 ports; yields the viewer's URL."""
    rerun = Path(sys.executable).with_name("rerun")
    env = {**os.environ, "XDG_CONFIG_HOME": str(config_dir), "XDG_DATA_HOME": str(config_dir)}
    subprocess.run([str(rerun), "analytics", "disable"], env=env, capture_output=True, check=True)
    web, grpc = free_port(), free_port()
    cmd = [str(rerun), "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web)]
    cmd += ["--port", str(grpc), str(rrd)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _wait_http(f"http://127.0.0.1:{web}/", time.monotonic() + 30.0)
        yield f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Frelay"
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def screenshot(rrd: Path, out: Path, width: int, height: int, timeout_s: float) -> bool:
    """Take the picture; True when the viewer settled before ``timeout_s``."""
    from PIL import Image  # noqa: PLC0415 (rerun-sdk brings Pillow)
    from selenium import webdriver  # noqa: PLC0415 (the screenshot extra)
    from selenium.webdriver.chrome.service import Service  # noqa: PLC0415

    with tempfile.TemporaryDirectory(prefix="asr-shot-") as tmp:
        options = webdriver.ChromeOptions()
        options.binary_location = str(CHROMIUM)
        for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={tmp}/chromium"):
            options.add_argument(flag)
        options.add_argument(f"--window-size={width},{height}")
        with serving(rrd, Path(tmp) / "rerun") as url:
            driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
            try:
                driver.get(url)
                settled, png = _settle(driver, time.monotonic() + timeout_s)
            finally:
                driver.quit()
    image = Image.open(io.BytesIO(png)).convert("RGB")
    image.quantize(colors=128).save(out, optimize=True)
    return settled


def _settle(driver: object, deadline_s: float) -> tuple[bool, bytes]:
    """Screenshots a second apart until two are the same and show more than the
    loading screen (many colours), or the deadline; (settled, the last one)."""
    from PIL import Image  # noqa: PLC0415

    last = b""
    while True:
        time.sleep(1.0)  # a frame a second: the viewer redraws at its own pace
        png: bytes = driver.get_screenshot_as_png()  # type: ignore[attr-defined]
        colours = Image.open(io.BytesIO(png)).convert("RGB").getcolors(maxcolors=1 << 16)
        drawn = colours is None or len(colours) > 200
        if drawn and png == last:
            return True, png
        if time.monotonic() > deadline_s:
            return False, png
        last = png


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rrd", type=Path, help="the recording (.rrd)")
    parser.add_argument("out", type=Path, help="the PNG to write")
    parser.add_argument("--width", type=int, default=1600, help="window width, px")
    parser.add_argument("--height", type=int, default=1000, help="window height, px")
    parser.add_argument("--timeout", type=float, default=90.0, help="s to wait for a still frame")
    args = parser.parse_args(argv)
    for need, what in ((CHROMIUM, "chromium"), (CHROMEDRIVER, "chromium-driver")):
        if not need.exists():
            print(f"screenshot_rrd: {need} not found: apt install {what}", file=sys.stderr)
            return 2
    try:
        import selenium  # noqa: F401, PLC0415
    except ImportError:
        print("screenshot_rrd: needs selenium: pip install -e '.[screenshot]'", file=sys.stderr)
        return 2
    if not args.rrd.is_file():
        print(f"screenshot_rrd: {args.rrd}: no such file", file=sys.stderr)
        return 2
    settled = screenshot(args.rrd, args.out, args.width, args.height, args.timeout)
    size_kib = args.out.stat().st_size / 1024
    state = "settled" if settled else f"still changing at {args.timeout:.0f} s"
    print(f"screenshot_rrd: {args.out} ({size_kib:.0f} KiB, the viewer {state})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
