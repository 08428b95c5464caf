"""The bounds of reports.registry on synthetic signals with hand-computed answers."""

import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from reports.checks import Tolerances, summary_numbers, tolerances_for
from reports import registry
from reports.registry import evaluate

P = dict(K_f=5.0, rho_f=0.01, K_rdv=1.0, rho_rdv=0.1, rho_1=2.0, kappa=0.5, v_L_max=0.5, rho_2=0.5,
         v_max=2.0, k=0.9, delta=[1.0], Lambda=[0.6], **{"lambda": [0.4]})
TOL = Tolerances(angle=1e-6, distance=1e-6)


def _sig(t, mode, **kw):
    n = len(t)
    base = dict(z1=np.ones(n), z2=np.zeros(n), eps_f=np.zeros(n), eps_rdv=np.zeros(n),
                gamma=np.full(n, np.nan), clearance=np.full(n, 5.0))
    base.update(kw)
    sig = {k: np.asarray(v, float).reshape(n, 1) for k, v in base.items()}
    sig["mode"] = np.asarray(mode).reshape(n, 1)
    return sig


def _derived(Delta=1.5, Upsilon=None, t_ca=0.2 * math.pi):
    return {"t_ca": t_ca, "Delta": [Delta], "Upsilon": [Upsilon]}


def _by_id(checks):
    return {c.result.id: c.result for c in checks}


def test_eq11_violated_by_slow_decay():
    t = np.round(np.arange(0.0, 2.0001, 0.1), 10)
    eps = np.exp(-t)  # decays at rate 1 where the envelope decays at K_f = 5
    r = _by_id(evaluate(t, _sig(t, ["following"] * len(t), eps_f=eps), ["f"], P, _derived(), tolerances=TOL))
    b = r["eq11_eps_f_envelope"]

    def env(s):  # eq. 11 by hand, eps0 = 1, t0 = 0
        T = math.log(1 + 5 * 1 / 0.01) / 5
        return (1 + 0.01 / 5) * math.exp(-5 * s) - 0.01 / 5 if s < T else 0.0

    assert b.holds is False
    assert b.first_violation_t == pytest.approx(0.1)
    margins = {round(s, 1): env(s) - math.exp(-s) for s in t}
    worst = min(margins, key=margins.get)
    assert worst == 0.4
    assert b.worst_t == pytest.approx(0.4)
    assert b.margin == pytest.approx(1.002 * math.exp(-2.0) - 0.002 - math.exp(-0.4), rel=1e-9)
    assert (b.applies_from, b.applies_to) == (0.0, 2.0)


def test_eq11_holds_on_the_envelope_itself():
    # Solution of d|e|/dt = -K_f |e| - 0.02 from 0.5: faster than the
    # envelope's -K_f |e| - rho_f (rho_f = 0.01), so below it, equal at t0.
    t = np.linspace(0.0, 2.0, 201)
    eps = np.maximum((0.5 + 0.02 / 5) * np.exp(-5 * t) - 0.02 / 5, 0.0)
    r = _by_id(evaluate(t, _sig(t, ["following"] * len(t), eps_f=eps), ["f"], P, _derived(), tolerances=TOL))
    assert r["eq11_eps_f_envelope"].holds is True
    assert r["eq11_eps_f_envelope"].margin == pytest.approx(0.0, abs=1e-15)  # at t0, and once both are 0


def test_following_zone_and_conjecture5():
    t = np.round(np.arange(0.0, 2.0001, 0.1), 10)
    z1 = 1.0 + 0.1 * t
    r = _by_id(evaluate(t, _sig(t, ["following"] * len(t), z1=z1), ["f"], P, _derived(Delta=1.125), tolerances=TOL))
    b = r["following_z1_le_Delta"]
    assert b.holds is False
    assert b.first_violation_t == pytest.approx(1.3)  # 1.13 > 1.125, 1.12 is not
    assert b.margin == pytest.approx(1.125 - 1.2)
    c = r["conj5_z1"]  # max(Delta, z1(0)) = 1.125 over the whole run
    assert c.holds is False and c.first_violation_t == pytest.approx(1.3)


def test_rendezvous_envelopes_and_lemma2_deadline():
    t = np.round(np.arange(0.0, 2.0001, 0.05), 10)
    z1 = np.maximum(3.0 - 2.0 * t, 1.0)  # rho_1 = 2 from z1(0) = 3, delta reached at t = 1
    mode = np.where(t <= 1.0, "rendezvous", "following")
    r = _by_id(evaluate(t, _sig(t, mode, z1=z1), ["f"], P, _derived(), tolerances=TOL))
    # eps_rdv = 0 from t0 on, so t1 = t0 = 0 and eq. 17 is z1(t1) - rho_1 (t - t1): met exactly
    assert r["eq17_z1_envelope"].holds is True
    assert r["eq17_z1_envelope"].margin == pytest.approx(0.0, abs=1e-12)
    assert r["eq15_eps_rdv_envelope"].holds is True
    d = r["lemma2_T_rdv"]
    # T_rdv = (z1(t1) - delta)/rho_1 + ln(1 + K_rdv pi/rho_rdv)/K_rdv; reached at t = 1
    T_rdv = (3.0 - 1.0) / 2.0 + math.log(1 + math.pi / 0.1)
    assert d.holds is True
    assert d.margin == pytest.approx(T_rdv - 1.0)
    assert (d.applies_from, d.applies_to) == (0.0, 1.0)


def test_eq17_orientation_phase_then_late_decrease():
    # |eps_rdv| = 1 > kappa pi/2 = 0.785 until t = 0.5, so t1 = 0.5; z1 stays at 3.
    t = np.round(np.arange(0.0, 1.0001, 0.05), 10)
    eps = np.where(t < 0.5, 1.0, 0.0)
    r = _by_id(evaluate(t, _sig(t, ["rendezvous"] * len(t), z1=np.full(len(t), 3.0), eps_rdv=eps),
                        ["f"], P, _derived(), tolerances=TOL))
    b = r["eq17_z1_envelope"]
    # after t1 the envelope is 3 - 2 (t - 0.5): below 3 from the first sample after 0.5
    assert b.holds is False
    assert b.first_violation_t == pytest.approx(0.55)
    assert b.margin == pytest.approx(-2.0 * 0.5)  # at t = 1
    # Lemma 2 deadline T_rdv = (3 - 1)/2 + T_rdv_bar = 4.48 s is beyond the 1 s trace: undecided
    assert r["lemma2_T_rdv"].holds is None and "undecided" in r["lemma2_T_rdv"].detail


def test_eq20_and_Upsilon_during_avoidance_only():
    t = np.round(np.arange(0.0, 3.0001, 0.1), 10)
    mode = np.where((t >= 1.0) & (t <= 2.0), "avoidance", "following")
    gamma = np.full(len(t), np.nan)
    inside = (t >= 1.0) & (t <= 2.0)
    gamma[inside] = 2.0 - 0.25 * (t[inside] - 1.0)  # rho_2 = 0.5 promised, 0.25 delivered
    gamma[t == 1.5] = np.nan  # nobody takes part at that sample: not checked
    z2 = np.where(inside, 0.3, 5.0)  # large outside avoidance, where the bound does not apply
    Ups = 0.35
    r = _by_id(evaluate(t, _sig(t, mode, gamma=gamma, z2=z2), ["f"], P, _derived(Upsilon=Ups), tolerances=TOL))
    g = r["eq20_gamma_envelope"]
    assert g.holds is False
    assert g.first_violation_t == pytest.approx(1.1)
    assert g.margin == pytest.approx((2.0 - 0.5) - (2.0 - 0.25))  # at t = 2
    assert g.n_checked == 10 and "1 sample" in g.detail
    u = r["z2_le_Upsilon"]
    assert u.holds is True and u.margin == pytest.approx(0.05)
    assert (u.applies_from, u.applies_to) == (1.0, 2.0)
    # Conjecture 5 on z2 covers the whole run: max(0.35, z2(0) = 5) = 5 holds with margin 0
    assert r["conj5_z2"].holds is True and r["conj5_z2"].margin == pytest.approx(0.0)


def test_undefined_upsilon_is_not_applicable():
    t = np.linspace(0.0, 1.0, 11)
    # t_ca = 1 s, v_max = 2 m/s: 1 + lambda - t_ca v_max = 1.4 - 2 < 0, Upsilon undefined
    r = _by_id(evaluate(t, _sig(t, ["avoidance"] * 11, gamma=np.zeros(11)), ["f"], P,
                        _derived(Upsilon=None, t_ca=1.0), tolerances=TOL))
    assert r["z2_le_Upsilon"].holds is None and "undefined" in r["z2_le_Upsilon"].detail
    lam = r["lambda_gt_tca_vmax"]
    assert lam.holds is False and lam.margin == pytest.approx(0.4 - 1.0 * 2.0)


def test_min_separation_against_guaranteed_clearance():
    t = np.linspace(0.0, 1.0, 11)
    clearance = 1.0 - 0.5 * t  # closest approach 0.5 at t = 1
    # lambda = 0.4, t_ca v_max = 0.05*2 = 0.1: guaranteed clearance 0.3 -> holds with margin 0.2
    r = _by_id(evaluate(t, _sig(t, ["following"] * 11, clearance=clearance), ["f"], P,
                        _derived(t_ca=0.05), tolerances=TOL))
    s = r["min_separation"]
    assert s.holds is True and s.margin == pytest.approx(0.2) and s.worst_t == pytest.approx(1.0)
    # t_ca = 0.02 s: guaranteed clearance 0.4 - 0.04 = 0.36 m
    clearance2 = 1.0 - 0.7 * t  # 0.3 at t = 1, crosses 0.36 between t = 0.9 (0.37) and 1.0
    r2 = _by_id(evaluate(t, _sig(t, ["following"] * 11, clearance=clearance2), ["f"], P,
                         _derived(t_ca=0.02), tolerances=TOL))
    assert r2["min_separation"].holds is False
    assert r2["min_separation"].first_violation_t == pytest.approx(1.0)
    assert r2["min_separation"].margin == pytest.approx(0.3 - 0.36)


def test_tolerances_follow_semantics():
    assert tolerances_for({"name": "sampled", "surface_tol": 0.01}).angle == 0.01
    assert tolerances_for({"name": "continuous"}).angle == 1e-6


def test_summary_numbers():
    t = np.array([0.0, 1.0])
    x = np.array([[0.0, 3.0, 0.0], [0.0, 1.0, 0.0]])
    y = np.array([[0.0, 0.0, 4.0], [0.0, 0.0, 4.0]])
    s = summary_numbers(t, {"x": x, "y": y}, [[1.0, 2.0]])
    assert s["min_separation"] == pytest.approx(1.0) and s["min_separation_t"] == 1.0
    assert s["min_obstacle_distance"] == pytest.approx(min(math.hypot(1, 2), 2.0, math.hypot(1, 2)))


def test_registry_table_and_lookup():
    ids = [b.id for b in registry.BOUNDS]
    assert len(ids) == len(set(ids)) == 11
    assert registry.get("eq17_z1_envelope") is registry.EQ17
    with pytest.raises(KeyError, match="unknown bound id 'nope'"):
        registry.get("nope")
    assert {b.applies for b in registry.BOUNDS} <= {"following", "rendezvous", "avoidance", "run", "parameters"}
    # the generated table has one row per bound, in registry order
    rows = registry.markdown_table().splitlines()[2:]
    assert [r.split("|")[1].strip().strip("`") for r in rows] == ids
    # six cells per row: the |x| of a bound is escaped, not a cell separator
    assert all(len(re.split(r"(?<!\\)\|", r)) == 8 for r in rows)


def test_evaluate_order_and_robustness():
    # Two followers: the first follows inside Delta (z1 = 1 < 1.5), the second
    # leaves it (z1 = 2 > 1.5); neither ever enters rendezvous or avoidance.
    t = np.linspace(0.0, 1.0, 11)
    n = len(t)
    sig = {k: np.zeros((n, 2)) for k in ("z2", "eps_f", "eps_rdv")}
    sig.update(z1=np.c_[np.ones(n), np.full(n, 2.0)], gamma=np.full((n, 2), np.nan),
               clearance=np.full((n, 2), 5.0), mode=np.full((n, 2), "following"))
    P2 = dict(P, delta=[1.0, 1.0], Lambda=[0.6, 0.6], **{"lambda": [0.4, 0.4]})
    checks = evaluate(t, sig, ["a", "b"], P2, {"t_ca": 0.05, "Delta": [1.5, 1.5], "Upsilon": [None, None]},
                      tolerances=TOL)
    assert [(c.robot, c.id) for c in checks] == [(r, b.id) for r in "ab" for b in registry.BOUNDS]
    assert registry.robustness(checks, "following_z1_le_Delta", 0) == pytest.approx(0.5)
    assert registry.robustness(checks, "following_z1_le_Delta", 1) == pytest.approx(-0.5)
    # never in rendezvous: not applicable, robustness +inf
    c = next(c for c in checks if c.id == "eq17_z1_envelope" and c.robot == "a")
    assert c.holds is None and c.margin is None and c.robustness == math.inf
    assert registry.robustness(checks, "z2_le_Upsilon", 1) == math.inf  # Upsilon undefined
    # lambda - t_ca v_max = 0.4 - 0.1
    assert registry.robustness(checks, "lambda_gt_tca_vmax", 0) == pytest.approx(0.3)
    with pytest.raises(IndexError):
        registry.robustness(checks, "conj5_z1", 2)


def test_registry_imports_without_matplotlib():
    code = "import sys, reports.registry, reports.matrix, reports.figdata, reports.verdicts; " \
           "print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_import_reports_keeps_the_backend():
    env = dict(os.environ, MPLBACKEND="svg")
    code = "import reports, reports.figures, matplotlib; print(matplotlib.get_backend())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    assert out.stdout.strip() == "svg"
