"""The model's memos: what they recognise, and that results never depend on them."""

import numpy as np

from formation_model import scenario
from formation_model.model import AVOIDANCE, FOLLOWING, RENDEZVOUS, FormationModel
from hybrid import Memo


def test_memo_recognises_identity_then_bytes_and_forgets_beyond_size():
    calls = []

    def fn(t, x):
        calls.append((t, x.tolist()))
        return t + x.sum()

    memo = Memo(fn, size=2, by_value=True)
    x = np.array([1.0, 0.0])
    assert memo(0.0, x) == 1.0 and memo(0.0, x) == 1.0 and len(calls) == 1
    assert memo(0.0, x.copy()) == 1.0 and len(calls) == 1          # same bytes
    assert memo(0.0, np.array([1.0, -0.0])) == 1.0 and len(calls) == 2  # -0.0: other bytes
    assert memo(0.5, x) == 1.5 and len(calls) == 3                   # other time
    assert memo(0.0, x) == 1.0 and len(calls) == 4                   # evicted (size 2)
    ident = Memo(fn)
    ident(0.0, x)
    ident(0.0, x.copy())
    assert len(calls) == 6


def test_memo_of_keys_without_a_state():
    """An instant, or bytes, as the key (x left None): recognised by ==."""
    calls = []
    memo = Memo(lambda t: calls.append(t) or [t], size=2)
    first = memo(1.0)
    assert memo(1.0) is first and memo(2.0) == [2.0] and memo(1.0) is first and len(calls) == 2
    memo(3.0)
    assert memo(1.0) is not first and len(calls) == 4                # evicted (size 2)
    by_bytes = Memo(lambda key: calls.append(key) or len(key))
    assert by_bytes(np.arange(3).tobytes()) == by_bytes(np.arange(3).tobytes()) == 24 and len(calls) == 5


def test_callbacks_do_not_depend_on_what_the_memos_have_seen():
    sc = scenario.load("paper", overrides={"rendezvous_omega": "corrected"})
    rec = sc.record()
    rng = np.random.default_rng(3)
    m = FormationModel(rec)
    x0 = m.initial_state()
    n = m.n
    names = ("z1", "clearance", "s_eps_f", "s_C_alpha", "s_eps_rdv", "s_gate_rdv", "s_gamma", "s_gate_ca")
    modes = np.array([FOLLOWING, RENDEZVOUS, AVOIDANCE])
    participants = 0
    for k in range(12):
        x = x0 + rng.normal(scale=0.5, size=x0.shape)
        # followers around obstacle 0, so that the meeting points are exercised
        x[:n] = m.obstacles[0, 0] + rng.normal(scale=0.4, size=n)
        x[n:2 * n] = m.obstacles[0, 1] + rng.normal(scale=0.4, size=n)
        sigma = rng.choice([-1.0, 0.0, 0.5, 1.0], size=(n, 2))
        u = rng.normal(size=(4, n))
        # the same array at two instants; a copy with equal bytes; the control
        # and the plant asked first with other sides and inputs
        for t in (0.37 * k, 0.37 * k + 0.01):
            got = [getattr(m, f)(t, x.copy(), rec) for f in names]
            m.control(t, x, rec, modes, -sigma)
            m.plant(t, x, rec, modes, -u)
            got += [m.control(t, x, rec, modes, sigma), m.plant(t, x, rec, modes, u)]
            fresh = FormationModel(rec)
            ref = [getattr(fresh, f)(t, x, rec) for f in names]
            ref += [fresh.control(t, x, rec, modes, sigma), fresh.plant(t, x, rec, modes, u)]
            for a, b in zip(got, ref):
                assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
            participants += int((fresh.clearance(t, x, rec) <= fresh.r_exit).sum())
    assert participants > 20
