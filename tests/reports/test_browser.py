"""The HTML report in headless Chromium: every figure loads, no script error, the page is not blank."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from chromium import SKIP_REASON, check_page, find_chromium, screenshot  # noqa: E402

from reports.build import build_report  # noqa: E402

EXE = find_chromium()
pytestmark = pytest.mark.skipif(EXE is None, reason=SKIP_REASON)


@pytest.fixture(scope="module")
def reports_dir(tmp_path_factory):
    from formation_model import scenario, simulate_scenario

    sc = scenario.load("paper", overrides={"semantics": "sampled", "duration": 6.0})
    trace = simulate_scenario(sc)
    out = tmp_path_factory.mktemp("browser")
    single = build_report(sc, trace, out / "single", name="paper", feasibility=False)
    # An ensemble in the campaign contract, made up for the layout: one run in
    # two fails the eq. 11 bound of follower[0].
    ens = {"runs": 2, "confidence": 0.95, "stopping": {"rule": "fixed number of runs"},
           "verdicts": [{"id": b["id"], "robot": b["robot"], "holds": 1 if b["id"] == "eq11_eps_f_envelope" else 2,
                         "runs": 2, "fraction": 0.5 if b["id"] == "eq11_eps_f_envelope" else 1.0,
                         "ci": [0.0126, 0.9874] if b["id"] == "eq11_eps_f_envelope" else [0.1581, 1.0]}
                        for b in single["bounds"] if b["holds"] is not None]}
    build_report(sc, trace, out / "ensemble", name="paper", feasibility=False, ensemble=ens)
    return out


@pytest.mark.parametrize("which", ["single", "ensemble"])
def test_every_figure_loads_without_errors(reports_dir, which, tmp_path):
    d = reports_dir / which
    n_png = len(list((d / "figures").glob("*.png")))
    page = check_page(EXE, d / "report.html", tmp_path)
    assert page.images == n_png == 8  # verdict matrix + the seven figures
    assert page.broken == []
    assert page.errors == []


def test_a_broken_image_is_detected(tmp_path):
    # The checker itself: a truncated PNG must be reported as broken.
    bad = tmp_path / "bad.html"
    bad.write_text("<!DOCTYPE html><html><head></head><body><img alt='cut' "
                   "src='data:image/png;base64,iVBORw0KGgo='></body></html>")
    page = check_page(EXE, bad, tmp_path)
    assert page.images == 1 and page.broken == ["cut"]
    assert page.errors and page.errors[0].startswith("resource IMG")


def test_screenshot_is_not_blank(reports_dir, tmp_path):
    from matplotlib.image import imread

    png = screenshot(EXE, reports_dir / "ensemble" / "report.html", tmp_path / "shot.png", tmp_path,
                     width=1280, height=1600)
    img = imread(png)
    assert img.shape[:2] == (1600, 1280)
    # The top of the page holds the verdict matrix: red and green cells, not only text on white.
    rgb = img[..., :3]
    red = (rgb[..., 0] > 0.5) & (rgb[..., 1] < 0.2) & (rgb[..., 2] < 0.2)
    green = (rgb[..., 1] > 0.3) & (rgb[..., 0] < 0.2) & (rgb[..., 2] < 0.3)
    assert red.sum() > 1000 and green.sum() > 1000
    assert np.unique(rgb.reshape(-1, 3), axis=0).shape[0] > 50
