"""Start fast (issue 19): the command line imports the heavy libraries only when a command needs them,
and the seconds-long results of ``proofs.check`` are computed once per input and cached on disk.

The import checks read ``sys.modules`` of a fresh interpreter (behaviour, not timing).
"""

import json
import subprocess
import sys

import proofs
from formation_model import scenario

#: Loaded by commands that need them, never to build the parser or print the help.
HEAVY = ("sympy", "dask", "distributed", "scipy.stats", "matplotlib",
         # and, since the engine and the geometry load them on first use, scipy's
         # solvers and trees and networkx (~0.6 s of CPU of `formation --help`)
         "scipy.integrate", "scipy.optimize", "scipy.spatial", "scipy.special", "networkx")


def _loaded_after(code):
    out = subprocess.run([sys.executable, "-c", code + "\nimport json, sys\n"
                          f"print(json.dumps([m for m in {list(HEAVY)!r} if m in sys.modules]))"],
                         capture_output=True, text=True, timeout=120, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_parser_loads_no_heavy_library():
    # (an xfail while formation/commands/sweep.py read campaigns.sweep's limits, loading proofs, to build the parser)
    assert _loaded_after("import formation.cli\nformation.cli.build_parser()") == []


def test_the_parser_without_sweep_loads_no_heavy_library():
    # Every other command module: the same check with campaigns.sweep's own imports stubbed out, so
    # that an eager import anywhere else still fails this test.
    code = ("import sys, types\n"
            "stub = types.ModuleType('campaigns.sweep'); stub.MAX_POINTS = 1; stub.MAX_RUNS = 1\n"
            "stub.run_sweep = None; sys.modules['campaigns.sweep'] = stub\n"
            "import formation.cli\nformation.cli.build_parser()")
    assert _loaded_after(code) == []


def test_proofs_loads_its_submodules_on_first_use():
    assert _loaded_after("import proofs\nfrom proofs import ParameterError") == []
    assert "sympy" in _loaded_after("import proofs\nproofs.bounds")


def test_proofs_check_stays_the_function_after_the_submodule_is_imported():
    from proofs.check import margins_grid  # binds proofs.check to the module without the guard

    assert callable(proofs.check) and not isinstance(proofs.check, type(proofs))
    assert proofs.margins_grid is margins_grid


def test_check_results_are_cached_by_input(tmp_path, monkeypatch):
    from proofs.check import check as uncached

    monkeypatch.setenv(proofs.CACHE_ENV, str(tmp_path))
    sc = scenario.load("paper")
    first = proofs.check(sc.params, sc.variants, feasibility=False)
    files = list(tmp_path.glob("check-*.pickle"))
    assert len(files) == 1
    # the cached result is the computed one, read back
    assert proofs.check(sc.params, sc.variants, feasibility=False).to_json() == first.to_json()
    assert first.to_json() == uncached(sc.params, sc.variants, feasibility=False).to_json()
    # another input is another entry; a damaged entry is computed again and rewritten
    other = dict(sc.params, K_f=sc.params["K_f"] * 2)
    assert proofs.check(other, sc.variants, feasibility=False).params["K_f"] == other["K_f"]
    assert len(list(tmp_path.glob("check-*.pickle"))) == 2
    files[0].write_bytes(b"not a pickle")
    assert proofs.check(sc.params, sc.variants, feasibility=False).to_json() == first.to_json()
    assert files[0].read_bytes() != b"not a pickle"


def test_the_cache_can_be_turned_off(tmp_path, monkeypatch):
    monkeypatch.setenv(proofs.CACHE_ENV, "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    sc = scenario.load("paper")
    assert proofs.check(sc.params, sc.variants, lemmas=False, feasibility=False).holds in (True, False)
    proofs.check(sc.params, sc.variants, feasibility=False)
    assert not any(tmp_path.rglob("*.pickle"))
