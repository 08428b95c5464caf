"""Timings of certified admissibility (docs/certify.md): the default ``--certify paper`` and a 2-D paving.

Run with ``python benchmarks/bench_certify.py``; prints the wall time, the boxes evaluated and the leaves of each
case, and the time of the independent re-check of its certificate (target: under 30 s each on 2 cores).
"""
import sys
import time
from pathlib import Path

# run from a checkout without installing: the repository root holds the package
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from formation_model import scenario  # noqa: E402
from proofs import certificate, certify  # noqa: E402
from proofs.params import validate, validate_variants  # noqa: E402


def main():
    sc = scenario.load("paper")
    vp, variants = validate(sc.params), validate_variants(sc.variants)
    cases = [
        ("--certify paper (9 open parameters, default resolution)", {}),
        ("paving rho_1 x rho_rdv in [0.001, 10]^2, EPS = 1e-3, its 5 conditions",
         {"free": {"rho_1": (1e-3, 10.0), "rho_rdv": (1e-3, 10.0)}, "resolution": 1e-3,
          "conditions": ["rho_1_pos", "rho_rdv_pos", "rho_rdv_eq13", "rho_1_le_speed_gap", "v_rdv_le_v_max"],
          "stop_at_witness": False}),
    ]
    print(f"{'case':<72} {'time [s]':>9} {'boxes':>7} {'leaves (in/out/bd)':>20} {'re-check [s]':>13}")
    for name, kw in cases:
        t = time.perf_counter()
        cert = certify.certify(vp, variants, **kw)
        dt = time.perf_counter() - t
        doc = certificate.document(cert, scenario="paper", vp=vp, variants=variants)
        t = time.perf_counter()
        res = certificate.verify(doc)
        dv = time.perf_counter() - t
        n = cert.paving.counts()
        leaves = f"{n['inside']}/{n['outside']}/{n['boundary']}"
        print(f"{name:<72} {dt:9.2f} {cert.paving.boxes:7d} {leaves:>20} {dv:13.2f}"
              f"  {cert.verdict}{'' if res.ok else ' (re-check FAILED)'}")


if __name__ == "__main__":
    main()
