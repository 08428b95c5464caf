"""Issue 17: ``--force`` never deletes someone's files; ``export`` never writes over a
campaign; broken campaign files and traces are one line, not a traceback."""

import json
import os
import shutil

import numpy as np
import pytest

import hybrid
from formation.cli import main
from formation.common import STATES_PER_FOLLOWER
from hybrid.atomic import MARKER, OutputError, atomic_output_dir, check_campaign_dir, check_output_dir

SHORT = ["--semantics", "sampled", "--duration", "2"]
#: A small campaign: four sampled runs in this process.
SMALL = [*SHORT, "--runs", "4", "--workers", "1", "--no-progress"]
PRECIOUS = "precious\n"


def _one_error_line(capsys, command):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"formation {command}: error: ")
    return err[0]


def _foreign_folder(path, name="mine.txt"):
    """A folder of someone's files: ``name`` and a sub-folder with a file."""
    (path / "sub").mkdir(parents=True)
    (path / name).write_text(PRECIOUS)
    (path / "sub" / "deep.txt").write_text(PRECIOUS)
    return path


def _intact(path, name="mine.txt"):
    return ((path / name).read_text() == PRECIOUS and (path / "sub" / "deep.txt").read_text() == PRECIOUS
            and sorted(os.listdir(path)) == sorted([name, "sub"]))


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """A finished four-run ensemble (never modified: tests copy it)."""
    out = tmp_path_factory.mktemp("camp") / "ref"
    assert main(["ensemble", "paper", *SMALL, "--out", str(out)]) == 0
    return out


@pytest.fixture
def camp(campaign, tmp_path):
    """A copy of `campaign` a test may break."""
    return shutil.copytree(campaign, tmp_path / "ref")


# -- 1. --force replaces only the tool's own outputs ---------------------------------------

COMMANDS = {
    "simulate": ["simulate", "paper", *SHORT],
    "report": ["report", "paper", *SHORT, "--ensemble", "0"],
    "ensemble": ["ensemble", "paper", *SMALL],
    "sweep": ["sweep", "paper", *SHORT, "--grid", "K_f=1:2:2", "--no-progress"],
    "falsify": ["falsify", "paper", *SHORT, "--bound", "eq17_z1_envelope", "--over", "headings=0.3",
                "--optimizer", "random", "--budget", "2", "--trials", "1", "--workers", "1", "--no-progress"],
}


@pytest.mark.parametrize("name", ["mine.txt", ".bashrc"])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_force_refuses_a_folder_of_foreign_files(tmp_path, capsys, command, name):
    mine = _foreign_folder(tmp_path / "my", name)
    for extra in ([], ["--force"]):
        assert main([*COMMANDS[command], "--out", str(mine), *extra]) == 2
        line = _one_error_line(capsys, command)
        assert repr(name) in line and "no command of this tool wrote" in line
        assert "pass --force" not in line  # --force would not help: never suggested
        assert _intact(mine, name)


def test_export_into_a_foreign_folder_is_refused(camp, tmp_path, capsys):
    mine = _foreign_folder(tmp_path / "my")
    assert main(["export", str(camp), "--run", "1", "--out", str(mine), "--force"]) == 2
    assert "is a folder" in _one_error_line(capsys, "export")
    assert _intact(mine)


def test_force_still_replaces_an_earlier_output_of_another_kind(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "paper", *SHORT, "--out", str(out)]) == 0
    assert main(["report", "paper", *SHORT, "--ensemble", "0", "--out", str(out)]) == 2
    assert "pass --force" in _one_error_line(capsys, "report")
    assert main(["report", "paper", *SHORT, "--ensemble", "0", "--out", str(out), "--force"]) == 0
    assert (out / "report.md").is_file() and not (out / "trace.npz").exists()


def test_a_file_added_to_an_output_is_not_replaced_with_it(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "paper", *SHORT, "--out", str(out)]) == 0
    assert json.loads((out / MARKER).read_text())["entries"] == ["summary.json", "trace.npz"]
    (out / "notes.md").write_text(PRECIOUS)
    for extra in ([], ["--force"]):
        assert main(["simulate", "paper", *SHORT, "--out", str(out), *extra]) == 2
        assert "'notes.md'" in _one_error_line(capsys, "simulate")
    assert (out / "notes.md").read_text() == PRECIOUS


def test_a_marker_without_entries_vouches_for_its_folder(tmp_path):
    # Outputs written before the entries were recorded stay replaceable.
    old = tmp_path / "old"
    old.mkdir()
    (old / MARKER).write_text(json.dumps({"kind": "simulate"}))
    (old / "trace.npz").write_text("x")
    with atomic_output_dir(old, "simulate") as tmp:
        (tmp / "trace.npz").write_text("new")
    assert (old / "trace.npz").read_text() == "new"


def test_an_unreadable_marker_vouches_for_nothing(tmp_path):
    odd = tmp_path / "odd"
    odd.mkdir()
    (odd / MARKER).write_text("not json")
    with pytest.raises(OutputError, match=f"holds '{MARKER}'"):
        check_output_dir(odd, "simulate", force=True)


#: A campaign's layout as campaigns.store declares it (a part suffices here).
CAMPAIGN_ENTRIES = ("store", "campaign.json", "runs.csv")


def test_campaign_folder_check_accepts_its_layout_and_atomic_leftovers(tmp_path):
    folder = tmp_path / "c"
    (folder / "store").mkdir(parents=True)
    (folder / "runs.csv").write_text("run\n")
    (folder / ".runs.csv.k3j_x.tmp").write_text("half")  # a kill -9 during an atomic write
    check_campaign_dir(folder, CAMPAIGN_ENTRIES)
    check_campaign_dir(tmp_path / "new", CAMPAIGN_ENTRIES)  # missing: fine
    (folder / ".bashrc.x.tmp").write_text("")
    with pytest.raises(OutputError, match="'.bashrc.x.tmp'"):
        check_campaign_dir(folder, CAMPAIGN_ENTRIES)


def test_ensemble_force_still_discards_another_specs_store(camp, capsys):
    argv = ["ensemble", "paper", *SMALL, "--seed", "5", "--out", str(camp)]
    assert main(argv) == 2
    assert "another campaign spec" in _one_error_line(capsys, "ensemble")
    assert main([*argv, "--force"]) == 0


# -- 2. export never writes over a campaign -------------------------------------------------


@pytest.mark.parametrize("target", ["runs.csv", "campaign.json", "summary.json", "store/spec.json",
                                    "store/new.toml", "figures/x.toml", "."])
def test_export_never_onto_the_campaigns_files(camp, capsys, target):
    before = {p: p.read_bytes() for p in camp.rglob("*") if p.is_file()}
    for extra in ([], ["--force"]):
        assert main(["export", str(camp), "--run", "1", "--out", str(camp / target), *extra]) == 2
        assert "never overwritten" in _one_error_line(capsys, "export")
    assert {p: p.read_bytes() for p in camp.rglob("*") if p.is_file()} == before
    assert main(["export", str(camp), "--run", "2", "--out", str(camp.parent / "r2.toml")]) == 0


def test_export_inside_the_campaign_folder_needs_force(camp, capsys):
    inside = camp / "run1.toml"
    assert main(["export", str(camp), "--run", "1", "--out", str(inside)]) == 2
    assert "inside the campaign folder" in _one_error_line(capsys, "export")
    assert not inside.exists()
    assert main(["export", str(camp), "--run", "1", "--out", str(inside), "--force"]) == 0
    assert inside.read_text().startswith("# scenario ")
    assert main(["export", str(camp), "--run", "2", "--out", str(inside), "--force"]) == 0  # its own export


def test_export_over_a_foreign_file_needs_force_over_a_scenario_does_not(camp, tmp_path, capsys):
    other = tmp_path / "notes.toml"
    other.write_text(PRECIOUS)
    assert main(["export", str(camp), "--run", "1", "--out", str(other)]) == 2
    assert "not a scenario written by formation export" in _one_error_line(capsys, "export")
    assert other.read_text() == PRECIOUS
    assert main(["export", str(camp), "--run", "1", "--out", str(other), "--force"]) == 0
    assert main(["export", str(camp), "--run", "2", "--out", str(other)]) == 0  # an earlier export: replaced
    assert "seed" in other.read_text()


def test_export_write_errors_name_the_users_path(camp, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["export", str(camp), "--run", "1", "--out", str(afile / "x.toml")]) == 2
    line = _one_error_line(capsys, "export")
    assert str(afile / "x.toml") in line and ".tmp" not in line


def test_export_write_failure_names_the_users_path_not_the_temporary_file(camp, tmp_path, capsys,
                                                                           monkeypatch):
    import tempfile

    def full(*a, **k):  # what mkstemp raises on a full disk or a read-only folder, with its own name
        raise OSError(28, "No space left on device", str(tmp_path / ".x.toml.abc123.tmp"))

    monkeypatch.setattr(tempfile, "mkstemp", full)
    out = tmp_path / "x.toml"
    assert main(["export", str(camp), "--run", "1", "--out", str(out)]) == 2
    line = _one_error_line(capsys, "export")
    assert str(out) in line and "No space left" in line and ".tmp" not in line


# -- 3. a garbage or wrong-shape campaign.json ----------------------------------------------


@pytest.mark.parametrize("text", ["garbage", '{"spec": 3}', "[1]", '{"spec": {"kind": "ensemble"}}', "{}",
                                  '{"spec": {"kind": 1, "scenario": 2, "semantics": 3, "perturb": [], '
                                  '"seed": 0, "chunk_size": 4}}'])
def test_export_of_a_broken_campaign_json_is_one_line(camp, tmp_path, capsys, text):
    (camp / "campaign.json").write_text(text)
    assert main(["export", str(camp), "--run", "1", "--out", str(tmp_path / "x.toml")]) == 2
    assert "campaign.json" in _one_error_line(capsys, "export")
    assert not (tmp_path / "x.toml").exists()


def test_export_of_a_broken_runs_csv_is_one_line(camp, tmp_path, capsys):
    (camp / "runs.csv").write_text("run\nname = 'paper'\n")
    assert main(["export", str(camp), "--run", "1", "--out", str(tmp_path / "x.toml")]) == 2
    assert "runs.csv" in _one_error_line(capsys, "export")


def test_export_of_a_campaign_without_runs_says_so(camp, tmp_path, capsys):
    (camp / "runs.csv").unlink()
    assert main(["export", str(camp), "--run", "0", "--out", str(tmp_path / "x.toml")]) == 2
    line = _one_error_line(capsys, "export")
    assert "has no runs" in line and " - .. -" not in line


# -- 4. a trace of the wrong width ----------------------------------------------------------


@pytest.fixture(scope="module")
def short_trace(tmp_path_factory):
    out = tmp_path_factory.mktemp("trace") / "run"
    assert main(["simulate", "paper", *SHORT, "--out", str(out)]) == 0
    return hybrid.Trace.load(out / "trace.npz")


def _saved(trace, path, **arrays):
    for name, value in arrays.items():
        setattr(trace, name, value)
    trace.save(path)
    return path


@pytest.mark.parametrize("case", ["narrow_x", "wide_x", "modes"])
def test_a_trace_of_the_wrong_width_is_refused(short_trace, tmp_path, capsys, case):
    import copy

    tr = copy.deepcopy(short_trace)
    n = len(tr.agents)
    assert tr.x.shape[1] == STATES_PER_FOLLOWER * n
    if case == "narrow_x":
        bad = _saved(tr, tmp_path / "t.npz", x=tr.x[:, :-1])
    elif case == "wide_x":
        bad = _saved(tr, tmp_path / "t.npz", x=np.hstack([tr.x, tr.x[:, :STATES_PER_FOLLOWER]]))
    else:  # one agent fewer everywhere: consistent for hybrid, not for the 3 followers recorded
        tr.agents, tr.location_names = tr.agents[:-1], tr.location_names[:-1]
        tr.events = [e for e in tr.events if e.agent in tr.agents]
        tr.sliding = [s for s in tr.sliding if s.agent in tr.agents]
        bad = _saved(tr, tmp_path / "t.npz", modes=tr.modes[:, :-1])
    assert main(["zeno", str(bad)]) == 2
    line = _one_error_line(capsys, "zeno")
    assert "t.npz" in line and "3 followers" in line
    assert main(["report", "paper", *SHORT, "--ensemble", "0", "--trace", str(bad),
                 "--out", str(tmp_path / "rep")]) == 2
    assert "3 followers" in _one_error_line(capsys, "report")
    assert not (tmp_path / "rep").exists()


def test_a_trace_of_unequal_lengths_is_refused(short_trace, tmp_path, capsys):
    import copy

    bad = _saved(copy.deepcopy(short_trace), tmp_path / "t.npz", j=short_trace.j[:-1])
    assert main(["zeno", str(bad)]) == 2
    assert "different lengths" in _one_error_line(capsys, "zeno")


# -- 5. messages print plain numbers --------------------------------------------------------


def test_trace_errors_print_plain_numbers(short_trace, tmp_path, capsys):
    import copy

    x = short_trace.x.copy()
    x[20, 0] = np.nan
    bad = _saved(copy.deepcopy(short_trace), tmp_path / "nan.npz", x=x)
    assert main(["zeno", str(bad)]) == 2
    line = _one_error_line(capsys, "zeno")
    assert f"t={float(short_trace.t[20])!r}" in line and "np.float64" not in line
    cut = copy.deepcopy(short_trace)
    cut.t, cut.j, cut.x, cut.modes = cut.t[:-5], cut.j[:-5], cut.x[:-5], cut.modes[:-5]
    cut.save(tmp_path / "cut.npz")
    assert main(["zeno", str(tmp_path / "cut.npz")]) == 2
    line = _one_error_line(capsys, "zeno")
    assert "cut short" in line and "np.float64" not in line


def test_run_messages_print_plain_numbers():
    # A flow that blows up at t = 0.5: solve_ivp gives up at a numpy time just before it.
    def flow(t, x, p):
        return np.array([1.0 / (0.5 - t)]) if t < 0.5 else np.array([np.inf])

    auto = hybrid.Automaton("s", [hybrid.Location("a", flow=flow)], [])
    trace = hybrid.simulate(auto, np.array([0.0]), "a", (0.0, 1.0))
    assert trace.status == "solver_failed" and "at t=0.4999" in trace.message
    assert "np.float64" not in trace.message
