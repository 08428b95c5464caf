"""A Ctrl-C while the toolkit is being imported is exit 130 and one line (issue 17)."""

import importlib.abc
import sys

import formation.entry


class _InterruptImport(importlib.abc.MetaPathFinder):
    """Raises KeyboardInterrupt when ``formation.cli`` is imported, as a Ctrl-C during its imports does."""

    def find_spec(self, name, path=None, target=None):
        if name == "formation.cli":
            raise KeyboardInterrupt
        return None


def test_ctrl_c_while_importing_is_one_line_and_130(monkeypatch, capsys):
    monkeypatch.delitem(sys.modules, "formation.cli", raising=False)
    monkeypatch.setattr(sys, "meta_path", [_InterruptImport(), *sys.meta_path])
    assert formation.entry.main() == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["formation: interrupted while starting; nothing was done"]


def test_entry_runs_the_command_line(monkeypatch, capsys):
    import json
    monkeypatch.setattr(sys, "argv", ["formation", "check", "paper", "--json"])
    assert formation.entry.main() == 1          # section 4's values fail conditions: a verdict, exit 1
    assert json.loads(capsys.readouterr().out)["holds"] is False
