"""``ftws view FILE``: a result in 3-D in the browser (a local viser server), or its screenshot or HTML page."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ftws.cli.common import Command, UsageError, check_output_file, out
from ftws.view import browser
from ftws.view.viewer import DEFAULT_PORT, HAVE_VISER, INSTALL_HINT, screenshot, view, write_html

DESCRIPTION = """\
Show a result file in 3-D in the browser: voxel maps as boxes, (rho, z) maps revolved about the base z axis,
max-K curves as the annuli (or solids of revolution) of their bins, Gough-Stewart platform maps as their
reachable cells (an orientation map's over roll, pitch, yaw axes in degrees), coloured by K or the relative
manipulability, with a slider for tau showing W(tau) and its volume, a failure-set selector, and the arm
(or the platform, its struts from the base to the posed platform points, the critical ones red) at the
cell you click.  It serves http://HOST:PORT until Ctrl-C; with --screenshot or --html it writes
those files and exits instead.  Needs the view extra: pip install 'ftws[view]'; --screenshot also needs
Chromium (Debian: apt-get install chromium)."""


def port_number(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number 0 .. 65535, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number 0 .. 65535 (0: any free port), got {text!r}")
    return value


def threshold(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return value


def window_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, e.g. 1200x900, got {text!r}") from None
    if not (100 <= width <= 8000 and 100 <= height <= 8000):
        raise argparse.ArgumentTypeError(f"expected a width and height of 100 .. 8000 pixels, got {text!r}")
    return width, height


# ----------------------------------------------------------------- view
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "file", metavar="FILE", help="an ftws HDF5 result file (max-K voxels, (rho, z) map, curve or platform map)"
    )
    p.add_argument(
        "--port",
        type=port_number,
        default=None,
        help=f"the server's port (default {DEFAULT_PORT}, or any free one with --screenshot/--html; "
        "0: any free port; a taken port moves to the next free one)",
    )
    p.add_argument("--host", default="127.0.0.1", help="the address to serve on (default 127.0.0.1: this machine only)")
    p.add_argument(
        "--urdf",
        metavar="URDF",
        default=None,
        help="the URDF the result's robot came from: draw its meshes too (those whose files exist)",
    )
    p.add_argument(
        "--tau", type=threshold, default=None, help="the threshold shown at first (default: K_opt when known, else 0)"
    )
    p.add_argument(
        "--screenshot", metavar="PNG", default=None, help="write a screenshot of the page (headless Chromium)"
    )
    p.add_argument(
        "--html", metavar="HTML", default=None, help="write the 3-D scene as one self-contained page (opens offline)"
    )
    p.add_argument(
        "--size", type=window_size, default=(1200, 900), metavar="WxH", help="the screenshot's size (default 1200x900)"
    )


def run(args) -> int:
    if not HAVE_VISER:
        raise RuntimeError(f"view: the viewer needs viser: {INSTALL_HINT}")
    outputs = {"--screenshot": args.screenshot, "--html": args.html}
    for flag, name in outputs.items():
        if name is not None:
            check_output_file("view", flag, Path(name), inputs=[args.file])
    if args.screenshot is not None and not args.screenshot.lower().endswith(".png"):
        raise UsageError(f"view: --screenshot {args.screenshot} must name a .png file")
    if args.screenshot is not None and browser.missing() is not None:
        raise RuntimeError(f"view: --screenshot needs a browser: {browser.missing()}")
    offline = args.screenshot is not None or args.html is not None
    port = args.port if args.port is not None else (0 if offline else DEFAULT_PORT)
    viewer = view(args.file, port=port, host=args.host, urdf=args.urdf, block=False, verbose=not offline)
    try:
        if args.tau is not None:
            viewer.tau = args.tau
        if args.html is not None:
            out(f"wrote {write_html(viewer, args.html)}")
        if args.screenshot is not None:
            out(f"wrote {screenshot(viewer, args.screenshot, size=args.size)}")
    finally:
        if offline:
            viewer.stop()
    if not offline:
        out("Ctrl-C stops the viewer")
        viewer.wait()
    return 0


COMMAND = Command("view", "show a result file in 3-D in the browser (viser)", add_arguments, run, DESCRIPTION)
