"""Twins held together: the simulator's numeric formulas and tables against proofs' sympy ones.

``formation_model`` and ``proofs`` may not import each other (docs/design.md §1 and §8), so the
variant table, ``T_f_bar``, ``Delta``, ``rho_0``, the denominator and the control laws
exist in both; these tests hold each pair equal at seeded random points.
"""
import itertools
import math

import numpy as np
import pytest
import sympy as sp

import proofs
from proofs import bounds, lemmas
from proofs.symbols import SCALAR, denominator as sym_denominator

from formation_model import scenario, variants as fm_variants
from formation_model.avoidance import avoidance_control
from formation_model.following import denominator, following_control, rho_0
from formation_model.paper import paper_scenario
from formation_model.rendezvous import rendezvous_control

N_POINTS = 200  # random points per law and variant
RTOL = 1e-12    # the two sides evaluate the same formula in a different order


def _rng():
    return np.random.default_rng(20150815)


def _params(rng):
    """One random parameter point inside the meaningful domain."""
    d_min = rng.uniform(-0.8, 0.5)
    return {"d_min": d_min, "d_max": d_min + rng.uniform(0.01, 0.8), "v_L_max": rng.uniform(0.1, 1.0),
            "omega_L_max": rng.uniform(0.05, 1.0), "v_max": rng.uniform(1.0, 4.0), "omega_max": 1e12,
            "K_f": rng.uniform(0.1, 10.0), "rho_f": rng.uniform(1e-3, 2.0), "rho_1": rng.uniform(0.1, 3.0),
            "rho_rdv": rng.uniform(0.01, 3.0), "K_rdv": rng.uniform(0.1, 5.0), "kappa": rng.uniform(0.1, 0.9),
            "rho_2": rng.uniform(0.01, 10.0), "k": rng.uniform(0.05, 0.95), "eta_bar": rng.uniform(0.0, 0.2),
            "delta_min": 0.7, "delta_max": 1.3}


def _law(expr):
    syms = tuple(lemmas.LAW_SYMBOLS.values()) + tuple(SCALAR.values())
    fn = sp.lambdify(syms, expr, "numpy")
    names = tuple(lemmas.LAW_SYMBOLS) + tuple(SCALAR)

    def call(point, p):
        full = {**{k: 0.0 for k in lemmas.LAW_SYMBOLS}, **point, **p}
        return float(fn(*(full[n] for n in names)))
    return call


def test_variant_tables_and_defaults_are_one():
    assert proofs.VARIANTS == fm_variants.VARIANTS
    assert proofs.DEFAULT_VARIANTS == paper_scenario()["variants"]
    # check(params) without variants checks the reading the paper scenario runs
    sc = scenario.load("paper")
    assert proofs.check(sc.params, None, lemmas=False, feasibility=False).variants == sc.variants


def test_T_f_bar_Delta_rho_0_and_denominator_agree():
    rng = _rng()
    d_sym = sp.Symbol("d_min", real=True)
    for _ in range(N_POINTS):
        p = _params(rng)
        assert scenario.T_f_bar(p["K_f"], p["rho_f"]) == pytest.approx(
            float(bounds.T_f_bar(p["K_f"], p["rho_f"])), rel=RTOL)
        w = rng.uniform(-1.5, 1.5)
        for variant in ("literal", "corrected"):
            assert float(rho_0(w, p["d_min"], p["d_max"], p["eta_bar"], variant)) == pytest.approx(
                float(bounds.rho_0(variant)(w, p["d_min"], p["d_max"], p["eta_bar"])), rel=RTOL)
            expr = sym_denominator(variant).subs(SCALAR["d_min"], d_sym)
            assert float(denominator(p["d_min"], variant)) == pytest.approx(
                float(expr.subs(d_sym, p["d_min"])), rel=RTOL)
    # Delta: the scenario's, proofs.bounds', and the one check derives
    for K_f, rho_f, v_L_max in ((5.0, 0.01, 0.5), (1.3, 0.7, 0.35), (9.0, 1.5, 1.0)):
        sc = scenario.load("paper", {"K_f": K_f, "rho_f": rho_f, "v_L_max": v_L_max})
        delta = np.array(sc.params["delta"])
        from_bounds = bounds.Delta(delta, v_L_max, K_f, rho_f)
        derived = proofs.check(sc.params, sc.variants, lemmas=False, feasibility=False).derived["Delta"]
        assert sc.Delta() == pytest.approx(from_bounds, rel=RTOL)
        assert derived == pytest.approx(from_bounds, rel=RTOL)
        # and the paper's formula by hand
        assert sc.Delta()[0] == pytest.approx(delta[0] + v_L_max * math.log(1 + K_f * math.pi / rho_f) / K_f,
                                             rel=1e-12)


ALL_VARIANTS = [dict(zip(("denominator", "rendezvous_omega", "eta_v", "avoidance_exit"), combo))
                for combo in itertools.product(("literal", "corrected"), ("eq14", "eq16", "corrected"),
                                               ("zero", "bound"), ("corrected",))]


@pytest.mark.parametrize("variants", ALL_VARIANTS,
                         ids=["-".join(v.values()) for v in ALL_VARIANTS])
def test_numeric_control_laws_equal_the_sympy_laws(variants):
    laws = {name: _law(expr) for name, expr in lemmas.control_laws(variants).items()}
    rng = _rng()
    for _ in range(N_POINTS // 4):
        p = _params(rng)
        num = dict(K_f=p["K_f"], rho_f=p["rho_f"], eta_bar=p["eta_bar"], d_min=p["d_min"], d_max=p["d_max"])
        eps = rng.uniform(-math.pi, math.pi)
        sgn = float(np.sign(eps))
        omega_hat, v_hat = rng.uniform(-1.0, 1.0), rng.uniform(0.0, 1.0)
        s_c = float(rng.choice((-1.0, 1.0)))
        c = rng.uniform(0.0, 1.0)
        z1 = rng.uniform(0.5, 5.0)

        def arr(x):
            return np.array([x], dtype=float)

        # eq. 10 (turning) and eq. 12 (sliding on eps_f = 0, z_1i beyond delta_tilde: zeta = 1)
        _, omega = following_control(arr(eps), arr(sgn), arr(s_c), arr(z1), arr(v_hat), arr(omega_hat),
                                     delta=arr(0.1), delta_tilde=arr(0.2), variant=variants["denominator"], **num)
        assert omega[0] == pytest.approx(laws["omega_f"](
            {"e": abs(eps), "s": sgn, "w": abs(omega_hat), "s_w": float(np.sign(omega_hat))}, p), rel=RTOL)
        v, _ = following_control(arr(0.0), arr(0.0), arr(s_c), arr(z1), arr(v_hat), arr(omega_hat),
                                 delta=arr(0.1), delta_tilde=arr(0.2), variant=variants["denominator"], **num)
        assert v[0] == pytest.approx(laws["v_f"]({"s_c": s_c, "v_hat": v_hat}, p), rel=RTOL)
        # eq. 13 (gate open) and eq. 14 / 16 / corrected with that v_i
        C, S = s_c * c, float(rng.choice((-1.0, 1.0))) * rng.uniform(0.0, 1.0)
        v, omega = rendezvous_control(arr(eps), arr(sgn), arr(1.0), arr(z1), arr(C), arr(S), arr(v_hat),
                                      rho_rdv=p["rho_rdv"], K_rdv=p["K_rdv"], eta_bar=p["eta_bar"],
                                      d_min=p["d_min"], d_max=p["d_max"], omega_max=p["omega_max"],
                                      variant=variants["denominator"],
                                      omega_variant=variants["rendezvous_omega"], eta_v_variant=variants["eta_v"])
        assert v[0] == pytest.approx(laws["v_rdv"]({"e": abs(eps), "c": c, "s_c": s_c, "v_hat": v_hat}, p),
                                     rel=RTOL, abs=1e-15)
        expect = laws["omega_rdv"]({"e": abs(eps), "s": sgn, "c": abs(S), "s_c": float(np.sign(S)),
                                    "v_hat": v_hat, "z": z1, "v": float(v[0])}, p)
        if variants["rendezvous_omega"] == "eq16":
            expect = float(np.clip(expect, -p["omega_max"], p["omega_max"]))  # eq16 reading saturates
        assert omega[0] == pytest.approx(expect, rel=1e-10)
        # eq. 19 with rho_ca at its lower bound
        d_c = rng.uniform(0.01, 3.0)
        _, omega = avoidance_control(arr(sgn), arr(1.0), arr(d_c), v_max=p["v_max"], rho_2=p["rho_2"],
                                     d_min=p["d_min"], d_max=p["d_max"], omega_max=p["omega_max"],
                                     variant=variants["denominator"])
        assert omega[0] == pytest.approx(laws["omega_ca"]({"e": abs(eps), "s": sgn, "d_c": d_c}, p), rel=RTOL)
