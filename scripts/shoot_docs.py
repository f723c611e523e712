"""Screenshots of the built documentation site with headless Chromium, for review.

    make docs && .venv/bin/python scripts/shoot_docs.py [--out runs/docs_shots] [PAGE ...]

Renders the landing page and two others (default: ``index``, ``environment``,
``tutorials/own_operator``) from ``docs/_build/html`` to PNG files named after the pages.
It needs Debian's ``chromium-headless-shell`` or ``chromium`` (``apt-get install -y
chromium-headless-shell``); it is not run by the tests. Each run uses a fresh browser
profile in a temporary folder and turns off everything that would reach the network.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser")
DEFAULT_PAGES = ("index", "environment", "tutorials/own_operator")
QUIET_FLAGS = (
    "--headless", "--disable-gpu", "--no-first-run", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--hide-scrollbars",
)


def find_browser() -> str:
    """The first headless-capable Chromium on PATH; exit with the install hint if none."""
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    raise SystemExit("shoot_docs.py: no Chromium found (tried "
                     f"{', '.join(BROWSERS)}); apt-get install -y chromium-headless-shell")


def shoot(browser: str, page: Path, png: Path, width: int, height: int) -> None:
    """Render one HTML file to ``png`` at ``width`` × ``height`` CSS pixels."""
    with tempfile.TemporaryDirectory(prefix="shoot-docs-") as profile:
        argv = [browser, *QUIET_FLAGS, f"--user-data-dir={profile}",
                f"--window-size={width},{height}", f"--screenshot={png}", page.as_uri()]
        if _is_root():
            argv.insert(1, "--no-sandbox")  # Chromium refuses to run as root with its sandbox
        done = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    if done.returncode != 0 or not png.is_file():
        raise SystemExit(f"shoot_docs.py: {browser} failed on {page}: {done.stderr.strip()[-500:]}")


def _is_root() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("pages", nargs="*", default=list(DEFAULT_PAGES),
                        help=f"pages without .html (default: {' '.join(DEFAULT_PAGES)})")
    parser.add_argument("--html", type=Path, default=ROOT / "docs" / "_build" / "html",
                        help="the built site (make docs)")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "docs_shots")
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=1600)
    args = parser.parse_args(argv)
    missing = [p for p in args.pages if not (args.html / f"{p}.html").is_file()]
    if missing:
        parser.error(f"no {', '.join(f'{p}.html' for p in missing)} in {args.html}; "
                     "run make docs first")
    browser = find_browser()
    args.out.mkdir(parents=True, exist_ok=True)
    for page in args.pages:
        png = args.out / f"{page.replace('/', '_')}.png"
        shoot(browser, (args.html / f"{page}.html").resolve(), png, args.width, args.height)
        print(png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
