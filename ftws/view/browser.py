"""Headless Chromium driven by Playwright: the viewer's page opened, waited for and photographed.

Playwright (in the ``view`` extra) drives the system's Chromium (Debian's
``chromium`` package, ``/usr/bin/chromium``), never a browser it downloads;
``FTWS_CHROMIUM`` names another executable.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import shutil
import time

import numpy as np
from matplotlib import image

HAVE_PLAYWRIGHT = importlib.util.find_spec("playwright") is not None
BROWSER_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
# Software WebGL (no GPU in a headless container): SwiftShader through ANGLE.
BROWSER_ARGS = ("--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist")
# viser warns on the page that WebGL runs in software; in a screenshot that note is noise.
HIDE_NOTES = ".mantine-Notifications-root, .mantine-Notification-root { display: none !important; }"


def find_browser() -> str | None:
    """The Chromium executable: ``$FTWS_CHROMIUM``, else the first of :data:`BROWSER_NAMES` on the PATH."""
    named = os.environ.get("FTWS_CHROMIUM")
    if named:
        return named if os.access(named, os.X_OK) else None
    return next((path for path in map(shutil.which, BROWSER_NAMES) if path), None)


def missing() -> str | None:
    """What is missing to drive a browser (a line saying what to install), or None."""
    if not HAVE_PLAYWRIGHT:
        return "playwright is not installed: pip install 'ftws[view]'"
    if find_browser() is None:
        return "no Chromium found: install Debian's chromium (apt-get install chromium) or set FTWS_CHROMIUM"
    return None


def png_pixels(png: bytes) -> np.ndarray:
    """(H, W, 3) uint8: the RGB pixels of a PNG image."""
    pixels = image.imread(io.BytesIO(png), format="png")
    return (255 * pixels[..., :3]).round().astype(np.uint8) if pixels.dtype != np.uint8 else pixels[..., :3]


def has_colors(pixels: np.ndarray, colors: np.ndarray, tolerance: int = 40, at_least: int = 50) -> bool:
    """Whether at least ``at_least`` pixels lie within ``tolerance`` (per channel) of one of ``colors`` (K, 3)."""
    # Compare each distinct colour once, not each pixel: a page has far fewer colours than pixels.
    packed = pixels.reshape(-1, 3).astype(np.int32) @ np.array([1 << 16, 1 << 8, 1], np.int32)
    distinct, counts = np.unique(packed, return_counts=True)
    rgb = np.stack([distinct >> 16, (distinct >> 8) & 255, distinct & 255], axis=1)
    near = (np.abs(rgb[:, None, :] - np.asarray(colors, np.int32)[None]).max(axis=2) <= tolerance).any(axis=1)
    return int(counts[near].sum()) >= at_least


@contextlib.contextmanager
def launch():
    """A headless Chromium (Playwright's ``Browser``), for several :func:`page` calls (``chromium=``).

    Starting Playwright's driver and the browser is a second or more each time; a caller that opens
    many pages (the tests) starts them once.
    """
    reason = missing()
    if reason is not None:
        raise RuntimeError(f"a browser is needed: {reason}")
    from playwright.sync_api import sync_playwright  # deferred: optional, and heavy

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=find_browser(), args=list(BROWSER_ARGS))
        try:
            yield chromium
        finally:
            chromium.close()


@contextlib.contextmanager
def page(url: str, *, size=(1200, 900), timeout: float = 60.0, chromium=None):
    """A headless Chromium page at ``url`` once the viewer's GUI has arrived (its W(tau) line is shown).

    ``chromium``: a browser from :func:`launch` to open the page in (its own context, closed after);
    None launches one for this page alone.
    """
    if chromium is None:
        with launch() as own, page(url, size=size, timeout=timeout, chromium=own) as tab:
            yield tab
        return
    tab = chromium.new_page(viewport={"width": int(size[0]), "height": int(size[1])})
    try:
        tab.set_default_timeout(1000 * timeout)
        tab.goto(url)
        tab.add_style_tag(content=HIDE_NOTES)
        tab.get_by_text("W(tau =").first.wait_for()
        yield tab
    finally:
        tab.context.close()  # Browser.new_page made a context of its own for the page


def wait_for_colors(tab, colors: np.ndarray, timeout: float = 60.0) -> bytes:
    """Screenshots of the page until it shows ``colors`` (the cells drawn) and has settled (two in a row
    equal: new scene nodes fade in); the last one, as PNG (whatever it shows once ``timeout`` s have passed)."""
    deadline = time.monotonic() + timeout
    last = b""
    while True:
        shot = tab.screenshot()
        if (shot == last and (not len(colors) or has_colors(png_pixels(shot), colors))) or time.monotonic() > deadline:
            return shot
        last = shot
        time.sleep(0.3)
