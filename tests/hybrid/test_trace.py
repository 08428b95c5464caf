"""Trace save/load round trip and refusal of foreign files."""

import json
import zipfile

import numpy as np
import pytest

import hybrid
from hybrid_systems import relay, thermostat


def test_round_trip_is_exact(tmp_path, ball):
    tr = hybrid.simulate(ball, [1.0, 0.0], "fly", (0.0, 2.0), params={"g": 9.81, "e": np.float64(0.8)})
    path = tmp_path / "trace.npz"
    tr.save(path)
    back = hybrid.Trace.load(path)
    for name in ("t", "j", "x", "modes"):
        assert np.array_equal(getattr(tr, name), getattr(back, name))
    assert back.events == tr.events
    assert back.params == {"g": 9.81, "e": 0.8}
    assert back.status == tr.status and back.message == tr.message
    assert back.semantics == tr.semantics and back.stats == tr.stats
    assert back.zeno.to_dict() == tr.zeno.to_dict()


def test_sliding_intervals_survive(tmp_path):
    tr = hybrid.simulate(relay(0.5), [1.0], "on", (0.0, 3.0))
    tr.save(tmp_path / "r.npz")
    assert hybrid.Trace.load(tmp_path / "r.npz").sliding == tr.sliding


def test_other_version_is_refused(tmp_path):
    tr = hybrid.simulate(thermostat(), [20.0], "off", (0.0, 0.5))
    path = tmp_path / "t.npz"
    tr.save(path)
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files}
    meta = json.loads(str(arrays["meta"]))
    meta["format_version"] = 99
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)
    with pytest.raises(hybrid.TraceFormatError, match="version 99"):
        hybrid.Trace.load(path)


def test_corrupt_file_is_refused(tmp_path):
    path = tmp_path / "bad.npz"
    path.write_bytes(b"not a zip file at all")
    with pytest.raises(hybrid.TraceFormatError, match="not a readable hybrid trace"):
        hybrid.Trace.load(path)
    with zipfile.ZipFile(tmp_path / "other.npz", "w") as z:
        z.writestr("t.npy", b"junk")
    with pytest.raises(hybrid.TraceFormatError):
        hybrid.Trace.load(tmp_path / "other.npz")
