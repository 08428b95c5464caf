"""Every script of examples/ runs and prints numbers that match closed forms.

Each result line of an example reads ``<quantity>: simulated <v> closed_form
<w>`` (sampled lines add ``ts <h>``); the closed forms are computed in the
scripts from their docstrings' formulas, and checked here once more from the
same formulas written independently.
"""

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
LINE = re.compile(r"^(?P<name>.+?): simulated (?P<sim>\S+) closed_form (?P<ref>\S+)(?: ts (?P<ts>\S+))?$")


def run(name):
    out = subprocess.run([sys.executable, str(EXAMPLES / name)], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    rows = {}
    for line in out.splitlines():
        m = LINE.match(line)
        if m:
            rows[m["name"]] = (float(m["sim"]), float(m["ref"]), m["ts"] and float(m["ts"]))
    return out, rows


def test_every_example_is_covered():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == [
        "bouncing_ball.py", "sliding_family.py", "thermostat.py"]


def test_bouncing_ball():
    out, rows = run("bouncing_ball.py")
    assert "status: zeno" in out
    g, e, h = 9.81, 0.8, 1.0
    t1 = math.sqrt(2 * h / g)
    assert rows["first impact [s]"][1] == pytest.approx(t1, rel=1e-11)
    assert rows["accumulation time [s]"][1] == pytest.approx(t1 * (1 + 2 * e / (1 - e)), rel=1e-11)
    for sim, ref, _ in rows.values():
        assert sim == pytest.approx(ref, rel=1e-6)


def test_thermostat():
    out, rows = run("thermostat.py")
    assert rows["first heat [s]"][1] == pytest.approx(math.log(20 / 18), rel=1e-11)
    assert rows["heating [s]"][1] == pytest.approx(math.log(12 / 8), rel=1e-11)
    assert rows["cooling [s]"][1] == pytest.approx(math.log(22 / 18), rel=1e-11)
    sampled = {k: v for k, v in rows.items() if v[2]}
    assert len(sampled) == 3
    for name, (sim, ref, ts) in rows.items():
        if ts:      # the first sample at or after the crossing
            assert ref <= sim < ref + ts + 1e-12, name
        else:
            assert sim == pytest.approx(ref, rel=1e-8), name


def test_sliding_family():
    out, rows = run("sliding_family.py")
    assert "status: finished" in out
    starts = {k: v for k, v in rows.items() if k.startswith("sliding start")}
    want = [1.0 / 1.0, 0.5 / 0.5, 2.0 / 1.5, 0.25 / 0.1]
    assert [v[1] for v in starts.values()] == pytest.approx(want, rel=1e-11)
    for sim, ref, _ in starts.values():
        assert sim == pytest.approx(ref, rel=1e-8)
    assert rows["final max |x| [-]"][0] < 1e-9
