"""The campaign store verifies itself, and a campaign folder is all-or-nothing (issue 17).

Chunk files carry their range and a SHA-256 of their rows: each kind of
corruption (truncated, garbage, wrong shape, a missing row, an edited value,
two files swapped, a chunk of an older layout) is named in one warning line
and recomputed; an unreadable or foreign ``store/spec.json`` is refused in
one line naming it (exit 2 through the command line). Replacing a campaign
of another spec (``--force``) removes its outputs before anything of the
new spec is written; an unreachable scheduler writes nothing.

Most cases use the store alone with small hand-made rows (no simulation); a
few go through ``run_ensemble`` and the command line on a short sampled
ensemble, simulated once for the module. A ``kill -9`` is simulated by an
exception that nothing in the campaign catches (:class:`Killed`), raised from
the chunk function at a chosen chunk: deterministic, no sleep, no subprocess.
"""

import csv
import json
import re
import shutil
from pathlib import Path

import pytest

import campaigns.execute as execute_mod
from campaigns.ensemble import ensemble_spec, run_ensemble
from campaigns.execute import SchedulerError
from campaigns.falsify import FalsifySpec
from campaigns.store import Store, StoreError
from formation.cli import main
from formation_model import scenario

DURATION = 2.0
SEED = 7
#: A port where no Dask scheduler listens (discard): connecting fails at once.
NO_SCHEDULER = "tcp://127.0.0.1:9"
#: Chunks of the hand-made stores: three runs each.
CHUNKS = [(0, 3), (3, 6)]
WARNING = re.compile(r"^formation (ensemble|falsify): warning: store chunk (\S+) does not verify \((.+)\); "
                     r"recomputing$")


class Killed(BaseException):
    """Stands for ``kill -9``: not an ``Exception``, so no handler of the campaign takes it."""


def _base():
    return scenario.load("paper", overrides={"duration": DURATION, "semantics": "sampled"})


def _spec(seed=SEED):
    return ensemble_spec(_base(), seed=seed)


#: Runs per chunk of the command line's ensembles (the default, campaigns.jobs.chunk_size_for).
CHUNK = _spec().chunk_size
#: Runs of the module's reference ensemble: two sampled chunks (a full one + 8 runs).
RUNS = CHUNK + 8


def _rows(start, stop):
    """Hand-made rows: the run index and a few values of every JSON type."""
    return [{"run": k, "x": k / 3, "ok": k % 2 == 0, "none": None, "mode": "following"} for k in range(start, stop)]


def _chunk(out, start, stop):
    return Path(out) / "store" / f"chunk-{start:08d}-{stop:08d}.json"


@pytest.fixture
def stored(tmp_path):
    """A store of two verified chunks of hand-made rows."""
    out = tmp_path / "camp"
    store = Store(out, _spec())
    for a, b in CHUNKS:
        store.write(a, b, _rows(a, b))
    return out


def _edit(path, change):
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))


def _drop_row(doc):
    doc["rows"].pop(1)


def _edit_value(doc):
    doc["rows"][1]["x"] = 0.25


def _swap(out):
    a, b = _chunk(out, *CHUNKS[0]), _chunk(out, *CHUNKS[1])
    ta, tb = a.read_text(), b.read_text()
    a.write_text(tb)
    b.write_text(ta)


CORRUPTIONS = {
    "truncated": lambda p: p.write_text(p.read_text()[:40]),
    "garbage": lambda p: p.write_bytes(b"\x00\xffnot json at all"),
    "wrong shape (a number)": lambda p: p.write_text("3\n"),
    "wrong shape (rows not a list)": lambda p: _edit(p, lambda d: d.update(rows={"run": 0})),
    "wrong shape (a row not an object)": lambda p: _edit(p, lambda d: d["rows"].__setitem__(0, 5)),
    "a missing row": lambda p: _edit(p, _drop_row),
    "an edited value": lambda p: _edit(p, _edit_value),
    "older layout without checksum": lambda p: p.write_text(json.dumps(_rows(*CHUNKS[0]))),
    "run indices not the range": lambda p: _edit(p, lambda d: d["rows"][0].update(run=7)),
}


@pytest.mark.parametrize("name", list(CORRUPTIONS))
def test_a_chunk_that_does_not_verify_is_named_and_recomputed(stored, capsys, name):
    path = _chunk(stored, *CHUNKS[0])
    CORRUPTIONS[name](path)
    store = Store(stored, _spec())
    assert not store.done(*CHUNKS[0]) and store.done(*CHUNKS[1])
    assert not store.done(*CHUNKS[0])  # asked again (by the executor): still one line
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    m = WARNING.match(lines[0])
    assert m and m.group(2) == str(path), lines[0]
    # Recomputing stores a chunk that verifies and reads back as written.
    store.write(*CHUNKS[0], _rows(*CHUNKS[0]))
    assert Store(stored, _spec()).read(CHUNKS) == _rows(0, 6)
    assert capsys.readouterr().err == ""


def test_swapped_chunk_files_both_recomputed(stored, capsys):
    _swap(stored)
    store = Store(stored, _spec())
    assert [store.done(*c) for c in CHUNKS] == [False, False]
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and all(WARNING.match(line) for line in lines)
    assert all("range" in WARNING.match(line).group(3) for line in lines)


def test_the_reasons_say_what_is_wrong(stored, capsys):
    path = _chunk(stored, *CHUNKS[0])
    expected = {"a missing row": "2 rows for runs 0 .. 2", "an edited value": "checksum",
                "truncated": "unreadable", "older layout without checksum": "no checksum"}
    for name, words in expected.items():
        Store(stored, _spec()).write(*CHUNKS[0], _rows(*CHUNKS[0]))
        CORRUPTIONS[name](path)
        assert not Store(stored, _spec()).done(*CHUNKS[0])
        assert words in capsys.readouterr().err, name


def test_read_refuses_a_chunk_that_does_not_verify(stored):
    """A chunk corrupted after the executor checked it is an error, never silently fewer rows."""
    store = Store(stored, _spec())
    assert store.done(*CHUNKS[0])
    _edit(_chunk(stored, *CHUNKS[0]), _drop_row)
    with pytest.raises(StoreError, match="does not verify"):
        store.read(CHUNKS)


@pytest.mark.parametrize("text", ["{not json", "[1, 2]", '{"key": 5}', "\x00\x01", ""])
def test_unreadable_spec_json_refused_unless_force(stored, text):
    meta = stored / "store" / "spec.json"
    meta.write_text(text)
    with pytest.raises(StoreError) as err:
        Store(stored, _spec())
    msg = str(err.value)
    assert str(meta) in msg and "--force" in msg and "\n" not in msg
    assert meta.read_text() == text  # refused: nothing touched
    store = Store(stored, _spec(), force=True)
    assert not store.done(*CHUNKS[0])
    store.write(*CHUNKS[0], _rows(*CHUNKS[0]))
    assert Store(stored, _spec()).done(*CHUNKS[0])
    assert not _chunk(stored, *CHUNKS[1]).exists()  # the unknown store was discarded whole


def test_spec_json_edited_to_another_spec_refused(stored):
    """The key is checked against the spec recorded beside it, not just read."""
    meta = stored / "store" / "spec.json"
    doc = json.loads(meta.read_text())
    doc["spec"]["seed"] = SEED + 1
    meta.write_text(json.dumps(doc))
    with pytest.raises(StoreError, match="--force"):
        Store(stored, _spec())


def test_missing_spec_json_beside_chunks_refused(stored):
    (stored / "store" / "spec.json").unlink()
    with pytest.raises(StoreError, match="spec.json"):
        Store(stored, _spec())


def _falsify_spec():
    sc = _base()
    return FalsifySpec(scenario.to_raw(sc), "sampled", ("poses=0.2",), None, "always(z1_0 <= 9)", "random", 2, 2, 0)


def test_falsify_store_verifies_trials(tmp_path, capsys):
    spec = _falsify_spec()
    out = tmp_path / "f.partial"
    store = Store(out, spec)
    store.write(0, 1, [{"trial": 0, "best_robustness": 1.5}])
    store.write(1, 2, [{"trial": 1, "best_robustness": 2.5}])
    _edit(_chunk(out, 1, 2), lambda d: d["rows"][0].update(trial=0))  # the row of another trial
    again = Store(out, spec)
    assert again.done(0, 1) and not again.done(1, 2)
    assert "formation falsify: warning: store chunk" in capsys.readouterr().err
    (out / "store" / "spec.json").write_text("{")
    with pytest.raises(StoreError, match="--force"):
        Store(out, spec)


def test_falsify_cli_garbage_spec_json_is_one_line_exit_2(tmp_path, capsys):
    out = tmp_path / "fz"
    meta = tmp_path / "fz.partial" / "store" / "spec.json"
    meta.parent.mkdir(parents=True)
    meta.write_text("garbage")
    argv = ["falsify", "paper", "--set", f"duration={DURATION}", "--semantics", "sampled", "--spec",
            "always(clearance_1 >= 0.2)", "--over", "poses=0.1", "--optimizer", "random", "--budget", "1",
            "--trials", "1", "--workers", "1", "--no-progress", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(meta) in err[0] and "--force" in err[0], err
    assert meta.read_text() == "garbage" and not out.exists()


def test_falsify_unreachable_scheduler_writes_nothing(tmp_path, capsys):
    out = tmp_path / "fz"
    argv = ["falsify", "paper", "--set", f"duration={DURATION}", "--semantics", "sampled", "--spec",
            "always(clearance_1 >= 0.2)", "--over", "poses=0.1", "--optimizer", "random", "--budget", "1",
            "--trials", "1", "--scheduler", NO_SCHEDULER, "--no-progress", "--out", str(out)]
    assert main(argv) == 2
    assert "no Dask scheduler" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_ensemble_unreachable_scheduler_writes_nothing(tmp_path):
    out = tmp_path / "new"
    with pytest.raises(SchedulerError):
        run_ensemble(_base(), runs=4, out=out, seed=SEED, scheduler=NO_SCHEDULER, progress=False)
    assert not out.exists()


# -- through run_ensemble and the command line on real runs --------------------------------------


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished ensemble (seed 7, RUNS runs) made by :func:`_cli`: copied by the tests that change it."""
    out = tmp_path_factory.mktemp("finished") / "ens"
    assert main(_cli(out)) == 0
    return out


def _cli(out, runs=RUNS):
    """The command line of the :func:`finished` campaign (``runs`` is not part of its spec)."""
    return ["ensemble", "paper", "--semantics", "sampled", "--duration", str(DURATION), "--runs", str(runs),
            "--seed", str(SEED), "--workers", "1", "--no-progress", "--out", str(out)]


def _copy(finished, tmp_path):
    out = tmp_path / "ens"
    shutil.copytree(finished, out)
    return out


def _csv(out):
    with open(Path(out) / "runs.csv") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r.pop("wall_time_s")  # the one column that is not reproducible
    return rows




@pytest.mark.parametrize("name", ["a missing row", "an edited value", "truncated"])
def test_cli_recomputes_a_corrupted_chunk_to_the_same_campaign(finished, tmp_path, capsys, name):
    out = _copy(finished, tmp_path)
    path = _chunk(out, CHUNK, RUNS)
    if name == "truncated":
        CORRUPTIONS[name](path)
    else:
        _edit(path, {"a missing row": lambda d: d["rows"].pop(3),
                     "an edited value": lambda d: d["rows"][3].update(status="not finished")}[name])
    assert main(_cli(out)) == 0
    cap = capsys.readouterr()
    warnings = [line for line in cap.err.splitlines() if line.strip()]
    assert len(warnings) == 1 and WARNING.match(warnings[0]) and str(path) in warnings[0], cap.err
    assert cap.out.startswith(f"{RUNS} runs")
    assert _csv(out) == _csv(finished)
    assert json.loads((out / "summary.json").read_text())["runs_computed"] == RUNS - CHUNK


def test_cli_garbage_spec_json_is_one_line_exit_2(finished, tmp_path, capsys):
    out = _copy(finished, tmp_path)
    meta = out / "store" / "spec.json"
    meta.write_text("]]garbage")
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    assert main(_cli(out)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(meta) in err[0] and "--force" in err[0], err
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before


def _kill_at_chunk(monkeypatch, n):
    """Make the ``n``-th chunk computed (1-based) a ``kill -9``; the earlier ones give hand-made rows."""
    calls = []

    def chunk(spec_dict, start, stop):
        calls.append((start, stop))
        if len(calls) == n:
            raise Killed
        return _rows(start, stop)

    monkeypatch.setattr(execute_mod, "run_chunk", chunk)
    return calls


def test_killed_force_over_another_spec_leaves_no_old_output(finished, tmp_path, monkeypatch):
    out = _copy(finished, tmp_path)
    old_key = json.loads((out / "store" / "spec.json").read_text())["key"]
    _kill_at_chunk(monkeypatch, 2)
    with pytest.raises(Killed):
        run_ensemble(_base(), runs=RUNS, out=out, seed=SEED + 1, workers=1, force=True, progress=False)
    # Killed after the new spec's first chunk: only the new store, nothing of the old campaign.
    assert sorted(p.name for p in out.iterdir()) == ["store"]
    assert sorted(p.name for p in (out / "store").iterdir()) == [_chunk(out, 0, CHUNK).name, "spec.json"]
    key = json.loads((out / "store" / "spec.json").read_text())["key"]
    assert key == _spec(SEED + 1).key() != old_key


def test_killed_before_the_first_chunk_leaves_the_old_campaign_whole(finished, tmp_path, monkeypatch):
    out = _copy(finished, tmp_path)
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    _kill_at_chunk(monkeypatch, 1)
    with pytest.raises(Killed):
        run_ensemble(_base(), runs=RUNS, out=out, seed=SEED + 1, workers=1, force=True, progress=False)
    assert {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_killed_while_writing_outputs_leaves_no_output_of_the_other_size(finished, tmp_path, monkeypatch):
    """Same spec, fewer runs: the RUNS-run outputs go before the CHUNK-run ones are written."""
    import campaigns.report

    out = _copy(finished, tmp_path)

    def killed(*a, **k):
        raise Killed

    monkeypatch.setattr(campaigns.report, "write_ensemble_report", killed)
    with pytest.raises(Killed):
        main(_cli(out, runs=CHUNK))
    names = {p.name for p in out.iterdir()}
    assert not names & {"campaign.json", "report.html", "report.md", "figures"}
    if "runs.csv" in names:
        assert len(_csv(out)) == CHUNK
    if "summary.json" in names:
        assert json.loads((out / "summary.json").read_text())["runs"] == CHUNK
    assert len(list((out / "store").glob("chunk-*.json"))) == 2  # the store is untouched
