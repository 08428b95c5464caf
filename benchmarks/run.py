"""Run every benchmark of the project: ``python benchmarks/run.py``."""

import pathlib
import runpy
import sys

HERE = pathlib.Path(__file__).parent

if __name__ == "__main__":
    names = sys.argv[1:] or sorted(p.stem for p in HERE.glob("bench_*.py"))
    for name in names:
        print(f"\n== {name} ==")
        path = str(HERE / f"{name}.py")
        # each benchmark parses its own options: it must not see the names given here
        sys.argv = [path]
        runpy.run_path(path, run_name="__main__")
