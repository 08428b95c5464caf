"""Closed-loop behaviour: supervisor rules, convergence, semantics agreement, reproducibility."""

import json

import numpy as np
import pytest

from formation_model import scenario, signals, simulate_scenario
from formation.cli import main
from formation_model.model import FormationModel
from formation_model.supervisor import initial_modes

TWO = {"delta": 0.8, "delta_tilde": 1.0, "lambda": 0.5, "Lambda": 0.7}


def _scenario(**extra):
    raw = {"base": "paper", "obstacles": [], "params": dict(TWO)}
    for key, value in extra.items():
        if key in ("params", "variants", "solver"):
            raw.setdefault(key, {}).update(value)
        else:
            raw[key] = value
    return scenario.from_dict(raw)


def test_initial_modes_follow_eq_7():
    sc = _scenario(robots=[[0.5, 0.0, 0.0], [-3.0, 0.2, 0.0], [-3.0, -0.2, 0.0], [3.0, 3.0, 0.0]])
    m = FormationModel(sc.record())
    # 0: z1 = 0.5 <= lambda (leader too close) -> 3; 1, 2: 0.4 apart -> 3; 3: z1 = 4.2 > delta -> 2
    assert initial_modes(m, m.initial_state()) == ["avoidance", "avoidance", "avoidance", "rendezvous"]
    sc = _scenario(robots=[[0.7, 0.0, 0.0], [-3.0, 0.0, 0.0]])
    m = FormationModel(sc.record())
    assert initial_modes(m, m.initial_state()) == ["following", "rendezvous"]


@pytest.mark.parametrize("exit_variant, radius", [("corrected", 0.7), ("literal", 0.5)])
def test_follower_inside_lambda_starts_in_avoidance_and_leaves_outside_exit_radius(exit_variant, radius):
    sc = _scenario(robots=[[-4.0, 0.15, 1.0], [-4.0, -0.15, -1.0]], duration=6.0, semantics="sampled",
                   variants={"avoidance_exit": exit_variant})
    tr = simulate_scenario(sc)
    sig = signals(tr, sc)
    assert list(sig["mode"][0]) == ["avoidance", "avoidance"]
    for k in range(2):
        leave = [e for e in tr.events if e.agent == f"follower[{k}]" and e.source == "avoidance"]
        assert leave, "never left avoidance"
        i = int(np.flatnonzero(tr.t >= leave[0].t)[0])
        # at the sample that fires the exit the distance has just passed the radius: within one
        # sample of motion at v_max (1 + d_max) of both robots
        assert radius <= sig["clearance"][i, k] <= radius + 2 * 2.0 * 1.2 * 0.01
        assert np.all(sig["clearance"][:i, k] < radius)


def test_followers_reach_following_and_stay_within_Delta():
    # paper scenario without obstacles, with the rendezvous condition of eq. 13 satisfied
    # (rho_rdv > (v_L_hat + eta_bar)/cos^2(kappa pi/2) + rho_1 = (0.3+0.05)/0.75 + 0.2) and the
    # corrected denominators
    sc = scenario.from_dict({"base": "paper", "obstacles": [], "duration": 40.0, "semantics": "sampled",
                             "params": {"rho_rdv": 0.8, "rho_1": 0.2, "kappa": 1 / 3},
                             "variants": {"denominator": "corrected"}})
    tr = simulate_scenario(sc)
    sig = signals(tr, sc)
    Delta = np.array(sc.Delta())
    for k in range(3):
        mode = sig["mode"][:, k]
        first = np.flatnonzero(mode == "following")
        assert first.size, f"follower {k} never reached following"
        after = np.arange(first[0], len(tr.t))
        calm = after[mode[after] != "avoidance"]
        # within Delta_i after the first activation, up to one sample of relative motion
        assert sig["z1"][calm, k].max() <= Delta[k] + 0.03
        assert mode[-1] == "following"


def _agreement_scenario(sem):
    return scenario.from_dict({"base": "paper", "obstacles": [], "duration": 12.0, "semantics": sem,
                               "robots": [[-2.0, 1.2, 0.3], [-2.5, -1.5, -0.4]],
                               "params": dict(TWO, delta=[0.9, 1.1], delta_tilde=[1.1, 1.3], rho_rdv=0.8, rho_1=0.2),
                               "solver": {"rtol": 1e-7, "atol": 1e-8}})


def test_continuous_and_sampled_agree():
    sc_c, sc_s = _agreement_scenario("continuous"), _agreement_scenario("sampled")
    tr_c, tr_s = simulate_scenario(sc_c), simulate_scenario(sc_s)
    assert tr_c.status == tr_s.status == "finished"
    for k in range(2):
        lab = f"follower[{k}]"
        ev_c = [e for e in tr_c.events if e.agent == lab]
        ev_s = [e for e in tr_s.events if e.agent == lab]
        assert [e.edge for e in ev_c] == [e.edge for e in ev_s] and ev_c
        for a, b in zip(ev_c, ev_s):
            assert abs(a.t - b.t) <= 5 * 0.01
    sig_c, sig_s = signals(tr_c, sc_c), signals(tr_s, sc_s)
    grid = np.linspace(0.0, 12.0, 241)
    for k in range(2):
        zc = np.interp(grid, sig_c["t"], sig_c["z1"][:, k])
        zs = np.interp(grid, sig_s["t"], sig_s["z1"][:, k])
        # sampled-data heading is held within surface_tol = 0.01 rad of eps_f = 0, so over the
        # ~4 m travelled the positions may drift apart by ~0.04 m; 0.08 m leaves a factor 2
        assert np.abs(zc - zs).max() < 0.08


def test_same_seed_bit_identical_traces():
    sc = scenario.load("paper", overrides={"duration": 5.0, "semantics": "sampled"})
    a, b = simulate_scenario(sc), simulate_scenario(sc)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.t, b.t) and np.array_equal(a.modes, b.modes)
    assert a.events == b.events
    c = simulate_scenario(scenario.load("paper", overrides={"duration": 5.0, "semantics": "sampled",
                                                            "seed": 1}))
    assert not np.array_equal(a.x, c.x)


def test_cli_simulate_writes_trace_and_summary(tmp_path, capsys):
    import hybrid

    out = tmp_path / "run"
    rc = main(["simulate", "paper", "--semantics", "sampled", "--duration", "3", "--seed", "2",
               "--set", "K_f=4", "--set", "denominator=corrected", "--out", str(out)])
    assert rc == 0
    doc = json.loads((out / "summary.json").read_text())
    for key in ("status", "message", "semantics", "variants", "seed", "switches", "final_modes",
                "time_in_mode", "min_separation", "min_obstacle_distance", "rhs_evaluations",
                "wall_time_s"):
        assert key in doc
    assert doc["seed"] == 2 and doc["variants"]["denominator"] == "corrected"
    assert sum(doc["time_in_mode"]["follower[0]"].values()) == pytest.approx(3.0)
    tr = hybrid.Trace.load(out / "trace.npz")
    assert tr.params["K_f"] == 4.0 and tr.t[-1] == pytest.approx(3.0)
    # closest approach recomputed from the trace, leader included
    sig = signals(tr)
    pts = np.stack((sig["x"], sig["y"]), axis=-1)
    d = np.linalg.norm(pts[:, :, None] - pts[:, None], axis=-1) + 1e9 * np.eye(4)
    assert doc["min_separation"] == pytest.approx(d.min())
    assert "follower[0]" in capsys.readouterr().out


def test_cli_bad_input_exit_2_before_work(tmp_path, capsys):
    out = tmp_path / "bad"
    # a negative radius is meaningless (lambda > Lambda is a paper condition,
    # left to `formation check`)
    assert main(["simulate", "paper", "--set", "lambda=-1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "params.lambda[0]" in err and "-1" in err and "> 0" in err
    assert not out.exists()


@pytest.mark.parametrize("cmd", ["simulate", "check", "report", "zeno"])
def test_cli_help(cmd, capsys):
    with pytest.raises(SystemExit) as info:
        main([cmd, "--help"])
    assert info.value.code == 0 and "usage: formation " + cmd in capsys.readouterr().out
