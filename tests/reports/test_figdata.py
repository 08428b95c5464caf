"""Figure data functions (no drawing) on synthetic input, and the drawing smoke test."""

import subprocess
import sys

import networkx as nx
import numpy as np
import pytest

from reports import figdata
from reports.figures import snapshot_instants


def test_paths_data_snaps_instants_to_samples():
    t = np.array([0.0, 0.5, 1.0])
    x = np.arange(6.0).reshape(3, 2)
    d = figdata.paths_data(t, x, -x, ["L", "f"], [[1.0, 2.0]], [0.4], [0.6], [0.55, 1.0])
    assert [s["t"] for s in d["snapshots"]] == [0.5, 1.0]
    assert d["snapshots"][0]["x"].tolist() == [2.0, 3.0]
    assert d["obstacles"].shape == (1, 2)


def test_mode_timeline_segments_and_events():
    class E:
        def __init__(self, t, agent):
            self.t, self.agent, self.edge, self.source, self.target = t, agent, "e", "a", "b"

    t = np.array([0.0, 1.0, 1.0, 2.0])
    modes = np.array([["rendezvous", "following"], ["rendezvous", "following"],
                      ["following", "following"], ["following", "following"]])
    d = figdata.mode_timeline_data(t, modes, ["f1", "f2"], [E(1.0, "f1")])
    assert d["segments"][0] == [(0.0, 1.0, "rendezvous"), (1.0, 2.0, "following")]
    assert d["segments"][1] == [(0.0, 2.0, "following")]
    assert d["events"] == [[(1.0, "e", "a", "b")], []]
    assert d["modes"] == ["following", "rendezvous"]


def test_switching_data_dwell_of_closed_visits_only():
    t = np.array([0.0, 1.0, 1.0, 1.5, 1.5, 4.0])
    m = np.array(["r", "r", "f", "f", "r", "r"]).reshape(-1, 1)
    zeno = {"dwell": 0.01, "agents": {"f1": {"per_edge": {"r->f": 1, "f->r": 1}, "verdict": "none",
                                             "dwell_min": 0.5}}}
    d = figdata.switching_data(t, m, ["f1"], zeno)
    # closed visits: r on [0, 1] (1 s), f on [1, 1.5] (0.5 s); the last r visit is still open
    assert d["dwell"][0].tolist() == [0.5, 1.0]
    assert d["per_edge"] == [{"r->f": 1, "f->r": 1}]
    assert d["threshold"] == 0.01


def test_envelope_segments_use_interval_start():
    t = np.linspace(0.0, 2.0, 5)
    segs = figdata.envelope_segments(t, t * 0, lambda ts, iv: 1.0 - (ts - iv[0]), [(0.5, 1.5)])
    assert len(segs) == 1
    assert segs[0]["t"].tolist() == [0.5, 1.0, 1.5]
    assert segs[0]["bound"].tolist() == [1.0, 0.5, 0.0]


def test_automaton_data_ranks_parallel_edges():
    g = nx.MultiDiGraph(name="sup")
    g.add_edge("following", "rendezvous", key="a", label="z1 >= Delta")
    g.add_edge("following", "rendezvous", key="b", label="other")
    g.add_edge("rendezvous", "following", key="c", label="z1 <= delta")
    d = figdata.automaton_data(g)
    assert d["nodes"] == ["following", "rendezvous"]
    assert [(e[2], e[4]) for e in d["edges"]] == [("a", 0), ("b", 1), ("c", 0)]
    # two nodes on the unit circle: first on top, second at the bottom
    assert d["pos"]["following"] == pytest.approx((0.0, 1.0))
    assert d["pos"]["rendezvous"] == pytest.approx((0.0, -1.0))


def test_snapshot_instants():
    t = np.array([0.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0])
    m = np.array(["f", "f", "avoidance", "avoidance", "f", "avoidance", "f", "f"]).reshape(-1, 1)
    assert snapshot_instants(t, m, max_avoidance=1) == [0.0, 1.0, 4.0]
    assert snapshot_instants(t, m) == [0.0, 1.0, 3.0, 4.0]


def test_plots_render_png_headless():
    # a fresh interpreter: another test of this session may have imported pyplot
    code = """
import sys
import numpy as np
from reports import figdata, plots
t = np.linspace(0.0, 1.0, 11)
d = figdata.distances_data(t, np.c_[t, 1 - t], ["f1", "f2"], [1.2, 1.3], [0.4, 0.4])
png = plots.figure_png(plots.distances_plot(d))
assert png[:8] == b"\\x89PNG\\r\\n\\x1a\\n", png[:8]
# drawn without pyplot: no global figure registry was touched
assert "matplotlib.pyplot" not in sys.modules
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
