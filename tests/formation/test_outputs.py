"""hybrid.atomic.atomic_output_dir: a folder appears whole or not at all, checked before work."""

import errno
import json
import os
import subprocess
import sys

import pytest

from hybrid.atomic import MARKER, OutputError, atomic_output_dir, check_output_dir, output_kind


def _siblings(parent):
    return sorted(p.name for p in parent.iterdir())


def test_success_moves_the_folder_in_place_with_its_kind(tmp_path):
    dest = tmp_path / "run"
    with atomic_output_dir(dest, "simulate") as tmp:
        assert tmp.parent == tmp_path and tmp != dest
        (tmp / "a.txt").write_text("1")
        assert not dest.exists()  # nothing visible under the name until the end
    assert (dest / "a.txt").read_text() == "1"
    assert output_kind(dest) == "simulate"
    assert _siblings(tmp_path) == ["run"]


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_failure_leaves_nothing(tmp_path, exc):
    dest = tmp_path / "deep" / "run"
    with pytest.raises(exc):
        with atomic_output_dir(dest, "simulate") as tmp:
            (tmp / "a.txt").write_text("partial")
            raise exc()
    assert _siblings(tmp_path) == []  # the parents it created are gone too


def test_same_kind_is_replaced_as_a_whole(tmp_path):
    dest = tmp_path / "rep"
    with atomic_output_dir(dest, "report") as tmp:
        (tmp / "fig7.png").write_text("old figure")
        (tmp / "report.md").write_text("old")
    with atomic_output_dir(dest, "report") as tmp:
        (tmp / "report.md").write_text("new")
        assert (dest / "report.md").read_text() == "old"  # old stays until the new one is whole
    assert (dest / "report.md").read_text() == "new"
    assert not (dest / "fig7.png").exists()  # no stale figure of the earlier report
    assert _siblings(tmp_path) == ["rep"]


def test_interrupted_replacement_keeps_the_old_output(tmp_path):
    dest = tmp_path / "rep"
    with atomic_output_dir(dest, "report") as tmp:
        (tmp / "report.md").write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_output_dir(dest, "report") as tmp:
            (tmp / "report.md").write_text("half")
            raise KeyboardInterrupt
    assert (dest / "report.md").read_text() == "old"
    assert _siblings(tmp_path) == ["rep"]


def test_other_kind_needs_force_and_foreign_folders_are_refused_always(tmp_path):
    run = tmp_path / "run"
    with atomic_output_dir(run, "simulate") as tmp:
        (tmp / "trace.npz").write_text("x")
    with pytest.raises(OutputError, match="kind 'simulate'.*--force"):
        check_output_dir(run, "report")
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    for force in (False, True):  # someone's files: --force must not delete them (issue 17)
        with pytest.raises(OutputError, match="holds 'thesis.tex', which no command of this tool wrote"):
            check_output_dir(foreign, "report", force=force)
    assert (foreign / "thesis.tex").read_text() == "precious"
    (tmp_path / "empty").mkdir()
    check_output_dir(tmp_path / "empty", "report")  # an empty folder is fine
    with atomic_output_dir(run, "report", force=True) as tmp:
        (tmp / "report.md").write_text("r")
    assert sorted(os.listdir(run)) == [MARKER, "report.md"]


def test_unusable_destinations_are_refused_before_work(tmp_path):
    afile = tmp_path / "f"
    afile.write_text("x")
    cases = {"": "must name a folder", str(afile): "is a file", str(afile / "sub" / "run"): "which is a file",
             str(tmp_path / ("n" * 300)): "longer than the file system's limit of"}
    for path, message in cases.items():
        with pytest.raises(OutputError, match=message):
            with atomic_output_dir(path, "simulate"):
                pytest.fail("the body must not run")
    assert _siblings(tmp_path) == ["f"]


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_parent_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(OutputError, match="not writable"):
            check_output_dir(ro / "run", "simulate")
    finally:
        ro.chmod(0o755)


def test_disk_full_is_one_error_and_nothing_partial(tmp_path):
    dest = tmp_path / "run"
    with pytest.raises(OutputError, match="the disk is full.*nothing was written"):
        with atomic_output_dir(dest, "simulate") as tmp:
            (tmp / "trace.npz").write_text("half")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert _siblings(tmp_path) == []


def test_leftovers_of_killed_runs_are_cleaned(tmp_path):
    dest = tmp_path / "run"
    # A process that has ended: its pid names a run that can no longer finish.
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    pid = int(dead.stdout)
    with atomic_output_dir(dest, "simulate") as tmp:
        stem = tmp.name.split(str(os.getpid()))[0]
    leftover = tmp_path / f"{stem}{pid}-abc"
    leftover.mkdir()
    (leftover / "trace.npz").write_text("half")
    alive = tmp_path / f"{stem}{os.getpid()}-live"  # a concurrent run (this process): left alone
    alive.mkdir()
    with atomic_output_dir(dest, "simulate"):
        pass
    assert not leftover.exists() and alive.exists()


def test_marker_is_json_naming_the_kind(tmp_path):
    with atomic_output_dir(tmp_path / "r", "report"):
        pass
    assert json.loads((tmp_path / "r" / MARKER).read_text()) == {"kind": "report", "entries": []}


def test_interruption_between_the_renames_restores_the_old_output(tmp_path, monkeypatch):
    import hybrid.atomic as atomic

    dest = tmp_path / "rep"
    with atomic_output_dir(dest, "report") as tmp:
        (tmp / "report.md").write_text("old")
    real = os.replace
    calls = []

    def flaky(src, dst):
        calls.append((src, dst))
        if len(calls) == 2:  # 1: old output aside, 2: new folder into place
            raise KeyboardInterrupt
        return real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", flaky)
    with pytest.raises(KeyboardInterrupt):
        with atomic_output_dir(dest, "report") as tmp:
            (tmp / "report.md").write_text("new")
    assert (dest / "report.md").read_text() == "old"
    assert _siblings(tmp_path) == ["rep"]
