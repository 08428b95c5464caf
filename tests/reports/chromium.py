"""Render an HTML report in headless Chromium: do all images load, are there script errors?

Reusable by any test of an HTML report (paper report, campaign reports)::

    from tests.reports.chromium import find_chromium, check_page   # or via sys.path
    exe = find_chromium()
    if exe is None:
        pytest.skip(SKIP_REASON)
    page = check_page(exe, path_to_report_html, tmp_path)
    assert page.images > 0 and not page.broken and not page.errors

How: a copy of the page gets two small scripts, one at the top of ``<head>``
that records every ``error`` event (script errors, and resources that fail
to load), one that on ``load`` writes the number of images, those with
``naturalWidth == 0`` (broken) and the recorded errors into a ``<pre>``
element; Chromium's ``--dump-dom`` prints the DOM, from which that record is
read.  The report itself is not changed.  :func:`screenshot` renders the
original page to a PNG.
"""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

__all__ = ["FLAGS", "SKIP_REASON", "PageReport", "find_chromium", "check_page", "screenshot"]

#: Executables tried in order (Debian's package ``chromium`` installs the first).
_CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser", "google-chrome")

#: Flags for a sandbox-less, offline, reproducible headless run (no GPU, no
#: network services, no first-run UI); ``--user-data-dir`` is added per run.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync")

#: Virtual time Chromium lets pass before dumping [ms]: pages here have no
#: timers, so this only bounds waiting for the ``load`` event.
_VIRTUAL_TIME_MS = 10000

#: Wall-clock limit of one Chromium run [s] (a 2-core machine under load).
_TIMEOUT_S = 180

SKIP_REASON = ("headless Chromium not found (/usr/bin/chromium); install the Debian package 'chromium' "
               "(apt-get install -y chromium) to run the browser rendering tests")

_RECORDER = ("<script>window.__errors=[];window.addEventListener('error',function(e){"
             "var t=e.target;window.__errors.push(t&&t.tagName?('resource '+t.tagName+': '+String(t.src||'')"
             ".slice(0,60)):String(e.message));},true);</script>")
_REPORTER = ("<script>window.addEventListener('load',function(){var im=Array.prototype.slice.call("
             "document.images);var bad=im.filter(function(i){return !i.complete||i.naturalWidth===0;})"
             ".map(function(i){return i.alt||String(i.src).slice(0,60);});var p=document.createElement('pre');"
             "p.id='__page_check';p.textContent=JSON.stringify({images:im.length,broken:bad,"
             "errors:window.__errors});document.body.appendChild(p);});</script>")
_RECORD = re.compile(r"<pre id=\"__page_check\">(.*?)</pre>", re.S)


@dataclass(frozen=True)
class PageReport:
    """What the browser saw.

    Attributes
    ----------
    images : int
        Number of ``<img>`` elements.
    broken : list of str
        ``alt`` texts of the images that did not decode (``naturalWidth == 0``).
    errors : list of str
        Script errors and failed resource loads, in order.
    """

    images: int
    broken: list
    errors: list


def find_chromium() -> str | None:
    """Path of a Chromium executable, or ``None``."""
    for c in _CANDIDATES:
        found = shutil.which(c)
        if found:
            return found
    return None


def _run(exe: str, args: list[str], profile: Path) -> subprocess.CompletedProcess:
    profile.mkdir(parents=True, exist_ok=True)
    return subprocess.run([exe, *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True, text=True,
                          timeout=_TIMEOUT_S, check=False)


def check_page(exe: str, page: str | Path, tmp_dir: str | Path) -> PageReport:
    """Load ``page`` in headless Chromium and report images and errors.

    Parameters
    ----------
    exe : str
        From :func:`find_chromium`.
    page : str or pathlib.Path
        An HTML file.
    tmp_dir : str or pathlib.Path
        Scratch folder (the instrumented copy and a fresh browser profile).

    Returns
    -------
    PageReport

    Raises
    ------
    RuntimeError
        The record of the load handler is not in the dumped DOM (the page
        never finished loading, or Chromium failed); the message has
        Chromium's exit status and the end of its stderr.
    """
    page, tmp_dir = Path(page), Path(tmp_dir)
    text = page.read_text(encoding="utf-8")
    head = text.find("<head>")
    if head < 0:
        raise RuntimeError(f"{page}: no <head> element to instrument")
    text = text[:head + 6] + _RECORDER + text[head + 6:]
    end = text.rfind("</body>")
    text = (text[:end] + _REPORTER + text[end:]) if end >= 0 else text + _REPORTER
    # The copy sits beside the original so that relative references resolve the same way.
    copy = page.with_name(f".{page.stem}.chromium-check.html")
    copy.write_text(text, encoding="utf-8")
    try:
        out = _run(exe, ["--dump-dom", f"--virtual-time-budget={_VIRTUAL_TIME_MS}", copy.resolve().as_uri()],
                   tmp_dir / "profile-dom")
    finally:
        copy.unlink()
    m = _RECORD.search(out.stdout)
    if m is None:
        raise RuntimeError(f"chromium (exit {out.returncode}) produced no page record; stderr: {out.stderr[-800:]}")
    rec = json.loads(html.unescape(m.group(1)))
    return PageReport(int(rec["images"]), list(rec["broken"]), list(rec["errors"]))


def screenshot(exe: str, page: str | Path, png: str | Path, tmp_dir: str | Path, *,
               width: int = 1280, height: int = 2400) -> Path:
    """Render the top ``width`` x ``height`` pixels of ``page`` to ``png``.

    Returns
    -------
    pathlib.Path
        ``png``.

    Raises
    ------
    RuntimeError
        Chromium wrote no file.
    """
    png = Path(png)
    out = _run(exe, [f"--screenshot={png.resolve()}", f"--window-size={width},{height}",
                     "--hide-scrollbars", f"--virtual-time-budget={_VIRTUAL_TIME_MS}", Path(page).resolve().as_uri()],
               Path(tmp_dir) / "profile-shot")
    if not png.exists():
        raise RuntimeError(f"chromium (exit {out.returncode}) wrote no screenshot; stderr: {out.stderr[-800:]}")
    return png
