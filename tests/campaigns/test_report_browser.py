"""Campaign reports in headless Chromium: every figure loads, no script error.

Uses the page checker of the paper report's tests (tests/reports/chromium.py);
skipped with its stated reason where Chromium is not installed.
"""

import sys
from pathlib import Path

import pytest

from campaigns.ensemble import run_ensemble
from campaigns.sweep import run_sweep
from formation_model import scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "reports"))
from chromium import SKIP_REASON, check_page, find_chromium, screenshot  # noqa: E402


@pytest.fixture(scope="module")
def exe():
    found = find_chromium()
    if found is None:
        pytest.skip(SKIP_REASON)
    return found


def _check(exe, out, tmp_path, min_images):
    page = check_page(exe, out / "report.html", tmp_path)
    assert page.images >= min_images and not page.broken and not page.errors
    shot = screenshot(exe, out / "report.html", tmp_path / "shot.png", tmp_path)
    assert Path(shot).stat().st_size > 0


def test_ensemble_report_renders(exe, tmp_path):
    base = scenario.load("paper", overrides={"duration": 2.0, "semantics": "sampled"})
    out = tmp_path / "ens"
    run_ensemble(base, runs=4, out=out, perturb=["seed", "poses=0.1"], workers=1, progress=False)
    # matrix, fractions, margins, switches, runs per second
    _check(exe, out, tmp_path, 5)


def test_sweep_report_renders(exe, tmp_path):
    base = scenario.load("paper")
    out = tmp_path / "sw"
    run_sweep(base, ["K_f=0.5:6:20", "rho_f=0.01:1:20"], out=out, progress=False)
    _check(exe, out, tmp_path, 1)
