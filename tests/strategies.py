"""Generated scenarios over the whole valid domain, and corrupted (invalid) ones.

One generator, two sources of randomness (issue 11, "Generated scenarios"):

- :func:`scenarios` is a ``hypothesis`` strategy (shrinking, example
  database) for the property tests of ``tests/test_generated_scenarios.py``;
- :func:`sample_raw` draws the same generator from a seeded
  ``numpy.random.Generator`` for ``benchmarks/fuzz_scenarios.py`` (10 000
  runs: ``strategy.example()`` is not meant for bulk drawing).

Both go through :func:`build_raw`, which asks a :class:`Draws` object for
every random choice, so that the domain is written once. The generator aims
at the valid domain of :func:`formation_model.scenario.from_dict` and makes
no claim of its own about validity: the loader is the oracle. A raw
scenario it refuses is filtered out of the strategy (and counted by the
benchmark), so a loader rule that refuses what the docstring of
``_validate_params`` calls valid shows up as a filtered fraction, not as a
passing test.

What is covered, each with a stated probability in :func:`build_raw`:

- 1-20 followers, given as explicit poses or as ``robots.random``;
- placements "coincident but allowed": a robot or an obstacle at
  ``(1 + 10**u) COINCIDENT_FRACTION r`` of an earlier point, ``u`` in
  ``[-6, 3]`` (``r`` the pair's safety radius as ``_check_placement``
  defines it), so from just above the refusal threshold to ``r``;
  obstacles near robots and on the leader's path;
- disturbance boxes from tight to extreme (``d_min`` down to ``-1 + 1e-9``,
  ``d_max`` up to 100), seeded or as ``[disturbance] points``;
- gains spanning six decades (``K_f`` from 1e-3 to 1e3 ...), some of the
  check-reported ones (``rho_1``, ``rho_rdv``, ``K_rdv``, ``rho_2``,
  ``kappa``, ``k``) zero or negative, which the loader accepts;
- both semantics, every reading of every variant
  (:data:`formation_model.variants.VARIANTS`), every solver option over its
  range (:data:`formation_model.scenario.SOLVER_RANGES`);
- short runs: :class:`Domain` bounds the duration and ``t_s`` so that each
  example is cheap.

Invalid inputs: :func:`corruptions` lists named corruptions of a valid raw
scenario (bad types, NaN/inf, negative distances and durations, unknown
keys, wrong lengths), each breaking a rule the loader states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hypothesis import strategies as st

from formation_model.scenario import COINCIDENT_FRACTION, SOLVER_RANGES, from_dict, toml_text
from formation_model.variants import VARIANTS

__all__ = ["Domain", "FULL", "CHEAP", "Draws", "HypothesisDraws", "NumpyDraws", "build_raw",
           "scenarios", "raw_scenarios", "sample_raw", "Corruption", "corruptions", "to_toml_text"]


@dataclass(frozen=True)
class Domain:
    """Size limits of the generated runs (the rest of the domain is fixed).

    Attributes
    ----------
    followers : tuple of int
        Inclusive range of the number of followers.
    duration : tuple of float
        Range of the simulated time [s] (log-uniform).
    t_s : tuple of float
        Range of the sampling time [s] (log-uniform); with the duration it
        sets the number of samples, the main cost of a run.
    """

    followers: tuple = (1, 20)
    duration: tuple = (0.05, 2.0)
    t_s: tuple = (1e-3, 0.1)


#: The issue's domain: 1-20 followers, 0.05-2 s.
FULL = Domain()
#: For CI: the same shapes with at most ~100 samples per run (0.05-0.5 s,
#: ``t_s >= 5 ms``), so that a few hundred examples take seconds.
CHEAP = Domain(duration=(0.05, 0.5), t_s=(5e-3, 0.1))

#: Smallest exponent ``u`` of the "coincident but allowed" factor
#: ``1 + 10**u``: 1e-6 above the refusal threshold is far above the
#: round-off of ``hypot`` (1e-16 relative) yet "just above" it.
NEAR_EXP_MIN = -6.0
#: Largest exponent: ``1 + 10**3`` times the threshold ``1e-3 r`` is about
#: ``r``, the radius within which a start is only warned about.
NEAR_EXP_MAX = math.log10(1.0 / COINCIDENT_FRACTION)


class Draws:
    """The random choices :func:`build_raw` makes (one interface, two sources)."""

    def uniform(self, lo, hi):
        """A float in ``[lo, hi]``."""
        raise NotImplementedError

    def integer(self, lo, hi):
        """An int in ``[lo, hi]`` (inclusive)."""
        raise NotImplementedError

    def choice(self, options):
        """One element of the sequence ``options``."""
        raise NotImplementedError

    def log_uniform(self, lo, hi):
        """``10**u``, ``u`` uniform in ``[log10 lo, log10 hi]`` (``0 < lo <= hi``)."""
        return 10.0 ** self.uniform(math.log10(lo), math.log10(hi))

    def chance(self, p):
        """True with probability ``p``."""
        return self.uniform(0.0, 1.0) < p


class HypothesisDraws(Draws):
    """Choices drawn by a ``hypothesis`` ``draw`` (so they shrink)."""

    def __init__(self, draw):
        self._draw = draw

    def uniform(self, lo, hi):
        if lo == hi:
            return float(lo)
        return self._draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False))

    def integer(self, lo, hi):
        return self._draw(st.integers(lo, hi))

    def choice(self, options):
        return self._draw(st.sampled_from(list(options)))


class NumpyDraws(Draws):
    """Choices drawn from a seeded ``numpy.random.Generator``."""

    def __init__(self, rng):
        self._rng = rng

    def uniform(self, lo, hi):
        return float(self._rng.uniform(lo, hi))

    def integer(self, lo, hi):
        return int(self._rng.integers(lo, hi, endpoint=True))

    def choice(self, options):
        options = list(options)
        return options[int(self._rng.integers(len(options)))]


# -- the generator ------------------------------------------------------------------------


def _gain(d, lo, hi, p_wild=0.0):
    """A gain log-uniform in ``[lo, hi]``; with probability ``p_wild`` zero or
    negative (accepted by the loader, reported by ``formation check``)."""
    if p_wild and d.chance(p_wild):
        return d.choice((0.0, -d.log_uniform(lo, hi)))
    return d.log_uniform(lo, hi)


def _disturbance(d, n):
    """``d_min, d_max, chi, rand_amp`` and optional control points (eq. 1's box).

    Seeded disturbances need ``d_min <= -|chi|`` and ``d_max >= |chi| +
    rand_amp``; control points need ``d_min + |chi| <= P <= d_max - |chi|``
    (:mod:`formation_model.disturbance`).
    """
    if d.chance(0.75):
        # d_min from -1 + 1e-9 (extreme) to 0, log-spaced towards -1
        d_min = -1.0 + d.log_uniform(1e-9, 1.0)
        chi = d.choice((1.0, -1.0)) * d.uniform(0.0, -d_min) if d.chance(0.8) else 0.0
        rand_amp = d.uniform(0.0, 0.5) if d.chance(0.8) else 0.0
        d_max = abs(chi) + rand_amp + (d.log_uniform(1e-6, 100.0) if d.chance(0.8) else 0.0)
        return dict(d_min=d_min, d_max=d_max, chi=chi, rand_amp=rand_amp), None
    d_min = -1.0 + d.log_uniform(1e-9, 2.0)  # up to 1 (below it: literal divides by 1 - d_min)
    width = d.log_uniform(1e-6, 100.0)
    chi = d.uniform(0.0, 0.5 * width) * d.choice((1.0, -1.0))
    d_max = d_min + width
    lo, hi = d_min + abs(chi), d_max - abs(chi)
    K = d.integer(1, 4)
    points = [[[d.uniform(lo, hi) for _ in range(K)] for _ in range(2)] for _ in range(n)]
    return dict(d_min=d_min, d_max=d_max, chi=chi, rand_amp=d.uniform(0.0, 1.0)), points


def _per_follower(d, values):
    """A per-follower list, or one scalar for all when the values are equal and chance says so."""
    if len(set(values)) == 1 and d.chance(0.5):
        return values[0]
    return values


def _near(d, centre, radius):
    """A point at ``(1 + 10**u) COINCIDENT_FRACTION radius`` from ``centre``, any bearing."""
    dist = COINCIDENT_FRACTION * radius * (1.0 + 10.0 ** d.uniform(NEAR_EXP_MIN, NEAR_EXP_MAX))
    a = d.uniform(-math.pi, math.pi)
    return [centre[0] + dist * math.cos(a), centre[1] + dist * math.sin(a)]


def _leader(d, v_L_max, omega_L_max, duration):
    start = [d.uniform(-2.0, 2.0), d.uniform(-2.0, 2.0), d.uniform(-math.pi, math.pi)]
    if v_L_max > 0 and omega_L_max > 0 and d.chance(0.25):
        pts = [start[:2]]
        for _ in range(d.integer(1, 3)):
            step = d.uniform(0.1, 2.0)
            a = d.uniform(-math.pi, math.pi)
            pts.append([pts[-1][0] + step * math.cos(a), pts[-1][1] + step * math.sin(a)])
        return {"waypoints": pts, "speed": d.uniform(1e-3, 1.0) * v_L_max,
                "turn_rate": d.uniform(1e-3, 1.0) * omega_L_max}
    segments = []
    for _ in range(d.integer(1, 3)):
        segments.append([d.log_uniform(0.01, max(duration, 0.02)), d.uniform(0.0, 1.0) * v_L_max,
                         d.uniform(-1.0, 1.0) * omega_L_max])
    return {"start": start, "segments": segments}


def build_raw(d, domain=FULL):
    """A raw scenario dict (TOML schema) aimed at the valid domain.

    Parameters
    ----------
    d : Draws
    domain : Domain

    Returns
    -------
    dict
        For :func:`formation_model.scenario.from_dict`; not validated here.
    """
    n = d.integer(*domain.followers)
    duration = d.log_uniform(*domain.duration)
    dist, points = _disturbance(d, n)
    v_L_max = 0.0 if d.chance(0.05) else d.log_uniform(1e-3, 5.0)
    omega_L_max = 0.0 if d.chance(0.05) else d.log_uniform(1e-3, 2.0)
    lam = [d.log_uniform(0.05, 1.0) for _ in range(n)] if d.chance(0.5) else [d.log_uniform(0.05, 1.0)] * n
    Lam = [l_i * d.uniform(0.5 if d.chance(0.1) else 1.0, 2.0) for l_i in lam]   # < lambda: check-reported
    delta = [d.log_uniform(0.1, 3.0) for _ in range(n)]
    params = {
        **dist,
        "v_L_max": v_L_max, "omega_L_max": omega_L_max,
        "v_max": d.log_uniform(1e-2, 1e2), "omega_max": d.log_uniform(1e-1, 1e3),
        "K_f": d.log_uniform(1e-3, 1e3), "rho_f": d.log_uniform(1e-4, 1e2),
        "rho_1": _gain(d, 1e-3, 1e2, 0.1), "rho_rdv": _gain(d, 1e-3, 1e2, 0.1),
        "K_rdv": _gain(d, 1e-3, 1e2, 0.1), "rho_2": _gain(d, 1e-3, 1e2, 0.1),
        "kappa": d.uniform(-0.5, 1.5) if d.chance(0.1) else d.uniform(0.01, 0.99),
        "k": d.uniform(-0.5, 1.5) if d.chance(0.1) else d.uniform(0.01, 0.99),
        "eta_bar": 0.0 if d.chance(0.1) else d.log_uniform(1e-4, 1.0),
        "alpha": d.log_uniform(1e-2, 1e3), "beta": d.log_uniform(1e-2, 1e3),
        "rand_hold": d.log_uniform(1e-3, 10.0), "t_s": d.log_uniform(*domain.t_s),
        "delta_min": min(delta) * d.uniform(0.5, 1.0), "delta_max": max(delta) * d.uniform(1.0, 1.5),
        "meeting_band": 0.0 if d.chance(0.2) else d.uniform(0.0, 0.99) * min(lam),
        "delta": delta,
        "delta_tilde": [de + d.uniform(-0.1 if d.chance(0.1) else 0.0, 1.0) for de in delta],
        "lambda": _per_follower(d, lam), "Lambda": _per_follower(d, Lam),
    }
    if d.chance(0.3):
        params["Delta"] = [de + d.log_uniform(1e-3, 3.0) for de in delta]
    variants = {key: d.choice(values) for key, values in VARIANTS.items()}
    leader = _leader(d, v_L_max, omega_L_max, duration)
    lead_xy = leader["start"][:2] if "start" in leader else leader["waypoints"][0]
    lam_min = min(lam)
    # placements: explicit poses (some just above the coincidence threshold) or robots.random
    if d.chance(0.15):
        r_min = d.uniform(0.1, 3.0)
        robots = {"random": n, "r_min": r_min, "r_max": r_min + d.uniform(0.5, 5.0),
                  "placement_seed": d.integer(0, 1000)}
        xy = None
    else:
        xy, radius = [lead_xy], [lam_min]           # radius of a pair: min of the two (leader: min lambda)
        robots = []
        for i in range(n):
            if d.chance(0.2):
                j = d.integer(0, len(xy) - 1)
                p = _near(d, xy[j], min(radius[j], lam[i]))
            else:
                r, a = d.uniform(0.3, 5.0), d.uniform(-math.pi, math.pi)
                p = [lead_xy[0] + r * math.cos(a), lead_xy[1] + r * math.sin(a)]
            xy.append(p)
            radius.append(lam[i])
            robots.append([p[0], p[1], d.uniform(-math.pi, math.pi)])
    obstacles = []
    for _ in range(d.integer(0, 4) if d.chance(0.7) else 0):
        kind = d.choice(("free", "near", "path"))
        if kind == "near" and xy is not None:
            j = d.integer(0, len(xy) - 1)
            obstacles.append(_near(d, xy[j], radius[j]))       # obstacle pairs: the robot's radius
        elif kind == "path" and "start" in leader:
            th, s = leader["start"][2], d.uniform(0.05, 2.0)
            obstacles.append([lead_xy[0] + s * math.cos(th), lead_xy[1] + s * math.sin(th)])
        else:
            obstacles.append([d.uniform(-6.0, 6.0), d.uniform(-6.0, 6.0)])
    lo, hi, _ = SOLVER_RANGES["rtol"]
    solver = {"rtol": lo if d.chance(0.05) else d.log_uniform(1e-10, hi),
              "atol": d.log_uniform(1e-12, SOLVER_RANGES["atol"][1]),
              "surface_tol": 0.0 if d.chance(0.1) else d.uniform(0.0, SOLVER_RANGES["surface_tol"][1])}
    raw = {"name": "generated", "seed": d.integer(0, 2**31 - 1), "duration": duration,
           "semantics": d.choice(("continuous", "sampled")), "params": params, "variants": variants,
           "leader": leader, "robots": robots, "obstacles": obstacles, "solver": solver}
    if points is not None:
        raw["disturbance"] = {"points": points}
    return raw


def raw_scenarios(domain=FULL):
    """Strategy of raw scenario dicts that :func:`from_dict` accepts."""

    @st.composite
    def _raw(draw):
        return build_raw(HypothesisDraws(draw), domain)

    def _valid(raw):
        try:
            from_dict(raw)
        except ValueError:
            return False
        return True

    return _raw().filter(_valid)


def scenarios(domain=FULL):
    """Strategy of ``(raw, Scenario)`` pairs, the scenario validated by the loader."""
    return raw_scenarios(domain).map(lambda raw: (raw, from_dict(raw)))


def sample_raw(rng, domain=FULL):
    """One raw scenario drawn from ``rng`` by the same generator (not filtered).

    Parameters
    ----------
    rng : numpy.random.Generator
    domain : Domain

    Returns
    -------
    dict
    """
    return build_raw(NumpyDraws(rng), domain)


# -- invalid inputs -----------------------------------------------------------------------


@dataclass(frozen=True)
class Corruption:
    """One way of making a valid raw scenario invalid.

    Attributes
    ----------
    name : str
        What is wrong (for test ids).
    path : tuple
        Keys from the raw dict's top down to the value replaced (``()`` for
        an unknown key added at the top, see ``value``).
    value : object
        The replacement (or, for an unknown key, the added entry's value).
    field : str
        Prefix of the ``ScenarioError.field`` the loader must name.
    """

    name: str
    path: tuple
    value: object
    field: str

    def apply(self, raw):
        """A corrupted deep copy of ``raw``."""
        import copy
        out = copy.deepcopy(raw)
        node = out
        for key in self.path[:-1]:
            node = node[key]
        node[self.path[-1]] = self.value
        return out


def corruptions(raw):
    """Corruptions applicable to ``raw`` (each breaks one stated rule).

    Parameters
    ----------
    raw : dict
        A raw scenario from :func:`build_raw` that the loader accepts.

    Returns
    -------
    list of Corruption
    """
    n = len(raw["robots"]) if isinstance(raw["robots"], list) else raw["robots"]["random"]
    nan, inf = float("nan"), float("inf")
    out = [
        Corruption("duration nan", ("duration",), nan, "duration"),
        Corruption("duration negative", ("duration",), -1.0, "duration"),
        Corruption("duration string", ("duration",), "long", "duration"),
        Corruption("seed negative", ("seed",), -3, "seed"),
        Corruption("seed float", ("seed",), 1.5, "seed"),
        Corruption("semantics unknown", ("semantics",), "discrete", "semantics"),
        Corruption("t_s zero", ("params", "t_s"), 0.0, "params.t_s"),
        Corruption("t_s inf", ("params", "t_s"), inf, "params.t_s"),
        Corruption("v_max bool", ("params", "v_max"), True, "params.v_max"),
        Corruption("K_f string", ("params", "K_f"), "5", "params.K_f"),
        Corruption("alpha -inf", ("params", "alpha"), -inf, "params.alpha"),
        Corruption("d_min -1", ("params", "d_min"), -1.0, "params.d_min"),
        Corruption("lambda negative", ("params", "lambda"), [-0.5] * n, "params.lambda"),
        Corruption("delta negative", ("params", "delta"), [-0.1] * n, "params.delta"),
        Corruption("delta wrong length", ("params", "delta"), [1.0] * (n + 1), "params.delta"),
        Corruption("unknown param", ("params", "K_g"), 1.0, "params.K_g"),
        Corruption("unknown top key", ("colour",), "red", "colour"),
        Corruption("unknown solver key", ("solver", "method"), "RK45", "solver.method"),
        Corruption("rtol too large", ("solver", "rtol"), 10.0, "solver.rtol"),
        Corruption("variant unknown reading", ("variants", "denominator"), "both", "variants.denominator"),
        Corruption("obstacle row of 3", ("obstacles",), [[1.0, 2.0, 3.0]], "obstacles"),
        Corruption("obstacle nan", ("obstacles",), [[nan, 0.0]], "obstacles"),
    ]
    if isinstance(raw["robots"], list):
        # With robots.random the placement reads Lambda before it is
        # validated (a wrong field is named, or a traceback comes): reproduced
        # by test_random_placement_validates_Lambda_first, not generated here.
        out.append(Corruption("Lambda nan", ("params", "Lambda"), [nan] * n, "params.Lambda"))
        out.append(Corruption("Lambda string", ("params", "Lambda"), ["far"] * n, "params.Lambda"))
        bad = [list(r) for r in raw["robots"]]
        bad[0][0] = nan
        out.append(Corruption("robot nan", ("robots",), bad, "robots"))
        out.append(Corruption("robot on the leader", ("robots",),
                              [[*_leader_xy(raw), 0.0]] + [list(r) for r in raw["robots"][1:]], "robots[0]"))
    if "segments" in raw["leader"]:
        seg = [list(s) for s in raw["leader"]["segments"]]
        seg[0][0] = -1.0
        out.append(Corruption("leader segment negative duration", ("leader", "segments"), seg,
                              "leader.segments[0]"))
    return out


def _leader_xy(raw):
    leader = raw["leader"]
    return list(leader["start"][:2]) if "start" in leader else list(leader["waypoints"][0])


# -- TOML text ----------------------------------------------------------------------------


def to_toml_text(raw):
    """TOML text of a raw scenario dict (:func:`formation_model.scenario.toml_text`).

    Unlike :func:`formation_model.scenario.to_toml` it writes any raw dict,
    valid or not (NaN as ``nan``), and keeps ``robots.random`` and waypoint
    leaders as given, so that the files exercise the loader's TOML path.
    """
    return toml_text(raw, nonfinite=True)
