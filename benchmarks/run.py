"""Run every benchmark of the project: ``python benchmarks/run.py``."""

import pathlib
import runpy
import sys

HERE = pathlib.Path(__file__).parent

if __name__ == "__main__":
    names = sys.argv[1:] or sorted(p.stem for p in HERE.glob("bench_*.py"))
    for name in names:
        print(f"\n== {name} ==")
        runpy.run_path(str(HERE / f"{name}.py"), run_name="__main__")
