"""Redraw ``tools/annotate/screenshot.png`` (the README's picture of the page).

    python tools/annotate/make_screenshot.py [OUT.png]

Needs Playwright and Debian's chromium, as the browser tests do.  Copies a few
synthetic faces to a temporary folder, annotates three from their ground
truth, and on the fourth clicks most points as a user would, marking two
occluded, so the next point and its predicted place are on show.
"""

import os
import shutil
import sys
import tempfile
import threading

import aam
from aam.annotate_cli import server_module

HERE = os.path.dirname(os.path.abspath(__file__))
SYNTHETIC = os.path.join(HERE, "..", "..", "data", "synthetic", "test")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def main(out=os.path.join(HERE, "screenshot.png")):
    from playwright.sync_api import sync_playwright

    tmp = tempfile.mkdtemp(prefix="aam-annotate-shot-")
    folder = os.path.join(tmp, "faces")
    os.mkdir(folder)
    try:
        for k in range(8):
            shutil.copy(os.path.join(SYNTHETIC, f"face_{k:04d}.jpg"), folder)
        for k in range(3):
            shutil.copy(os.path.join(SYNTHETIC, f"face_{k:04d}.pts"), folder)
        gt = aam.read_pts(os.path.join(SYNTHETIC, "face_0003.pts"))
        srv = server_module().make_server(folder, port=0)
        threading.Thread(target=srv.serve_forever, daemon=True).start()
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=shutil.which("chromium") or "/usr/bin/chromium", args=ARGS)
            page = browser.new_page(viewport={"width": 1180, "height": 700})
            page.goto(srv.url + "#face_0003.jpg")
            page.wait_for_selector("body[data-ready='1']")
            for i, p in enumerate(gt[:61]):
                x, y = page.evaluate("p => window.annotate.clientOf(p)", [float(p[0]), float(p[1])])
                if i in (4, 5):
                    page.keyboard.down("Shift")
                page.mouse.click(x, y)
                page.keyboard.up("Shift")
            x, y = page.evaluate("p => window.annotate.clientOf(p)", [float(gt[47][0]), float(gt[47][1])])
            page.mouse.move(x, y)
            page.evaluate("() => window.annotate.flush()")
            page.wait_for_timeout(300)
            page.screenshot(path=out)
            browser.close()
        srv.shutdown()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    try:  # a palette PNG keeps the README light
        from PIL import Image

        img = Image.open(out).convert("RGB")
        if os.path.getsize(out) > 190_000:
            img = img.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.FLOYDSTEINBERG)
        img.save(out, optimize=True)
    except ImportError:
        pass
    print(f"{out}: {os.path.getsize(out) // 1024} KB")


if __name__ == "__main__":
    main(*sys.argv[1:])
