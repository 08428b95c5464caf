"""Scenarios: every parameter of a run, loaded and validated before it runs.

A scenario is the built-in ``paper`` (:mod:`formation_model.paper`) or a TOML
file (read with ``tomllib``)::

    name = "two followers"
    base = "paper"          # optional: start from the paper scenario
    seed = 3
    duration = 30.0
    semantics = "sampled"   # or "continuous"

    [params]                # ASCII paper symbols; per-follower ones as arrays
    K_f = 3.0               # or a scalar for all followers
    delta = [0.8, 1.0]
    lambda = 0.5

    [variants]
    denominator = "corrected"

    [leader]                # either piecewise-constant inputs ...
    start = [0.0, 0.0, 0.0]
    segments = [[10.0, 0.3, 0.0], [5.0, 0.3, 0.1]]   # (duration s, v_L m/s, omega_L rad/s)
    # ... or waypoints = [[0, 0], [5, 0]], speed = 0.3, turn_rate = 0.2

    robots = [[-1.0, 1.0, 0.0], [-1.0, -1.0, 0.0]]   # followers (x m, y m, theta rad)
    # or [robots] random = 2, r_min = 1.5, r_max = 3.0, placement_seed = 7
    obstacles = [[4.0, 1.0]]

    [solver]
    rtol = 1e-6             # continuous semantics
    atol = 1e-8
    surface_tol = 0.01      # sampled semantics: |s| <= tol counts as s = 0

    [disturbance]           # optional: the random part as K held values per
    points = [[[0.0, 0.1], [0.05, 0.05]], [[0.1, 0.0], [0.0, 0.1]]]
    # follower and channel, shape (n_followers, 2, K) (formation_model.disturbance)

Without ``base``, every parameter must be given. Unknown keys, missing keys
and out-of-domain values raise :class:`ScenarioError`, which names the field,
the value and the rule. ``overrides`` (the CLI's ``--set NAME=VALUE``) name a
parameter, a variant (``denominator`` or ``variants.denominator``), a solver
option (``solver.rtol``), ``seed``, ``duration``, ``semantics``, ``robots``,
``obstacles`` or ``disturbance.points``, and pass the same validation.

A scenario is written back with :func:`to_toml` / :func:`dump` (``load`` of
the file gives a scenario with the same :meth:`Scenario.record`), and a
perturbed copy of a scenario is made with :func:`with_overrides`, which
validates it like any scenario.

References
----------
Guerra et al. 2015, sections 2-4; docs/interfaces.md (parameter keys).
"""

import copy
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hybrid.atomic import atomic_write_text

from .disturbance import disturbance_range, points_range
from .leader import LeaderPath
from .paper import paper_scenario
from .variants import VARIANTS, check_variants

__all__ = ["Scenario", "ScenarioError", "load", "from_dict", "parse_override", "T_f_bar",
           "to_raw", "to_toml", "dump", "with_overrides",
           "SCALAR_PARAMS", "FOLLOWER_PARAMS", "SOLVER_KEYS"]

#: Scalar parameters (docs/interfaces.md).
SCALAR_PARAMS = ("d_min", "d_max", "v_L_max", "omega_L_max", "v_max", "omega_max", "K_f", "rho_f",
                 "rho_1", "rho_rdv", "K_rdv", "kappa", "rho_2", "k", "eta_bar", "alpha", "beta",
                 "chi", "rand_amp", "rand_hold", "t_s", "delta_min", "delta_max", "meeting_band")
#: Per-follower parameters; ``Delta`` is optional (derived when absent).
FOLLOWER_PARAMS = ("delta", "Delta", "delta_tilde", "lambda", "Lambda")
#: Solver options and their defaults.
SOLVER_KEYS = {"rtol": 1e-6, "atol": 1e-8, "surface_tol": 0.01}
_COUNTS = ("n_followers", "n_obstacles")
_TOP = ("name", "base", "seed", "duration", "semantics", "params", "variants", "leader", "robots",
        "obstacles", "solver", "disturbance")
#: Keys of the ``[disturbance]`` table.
_DISTURBANCE_KEYS = ("points",)
#: Top-level entries ``--set`` may replace as a whole.
_TOP_OVERRIDES = ("seed", "duration", "semantics", "robots", "obstacles")
_SEMANTICS = ("continuous", "sampled")


class ScenarioError(ValueError):
    """An invalid scenario.

    Attributes
    ----------
    field : str
        Dotted name of the offending entry (``params.lambda``).
    value : object
        The value found.
    rule : str
        The rule it breaks.
    """

    def __init__(self, field, value, rule):
        self.field, self.value, self.rule = field, value, rule
        super().__init__(f"{field} = {value!r}: {rule}")


def T_f_bar(K_f, rho_f):
    """Upper bound of the U1 orientation time, after eq. 11 [s].

    ``T_f_bar = ln(1 + K_f pi / rho_f) / K_f``.
    """
    return math.log1p(K_f * math.pi / rho_f) / K_f


@dataclass
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    name : str
    params : dict
        Paper parameters (floats; per-follower values as lists), plus
        ``n_followers`` and ``n_obstacles``. ``Delta`` only if given.
    variants : dict
        One reading per key of :data:`formation_model.variants.VARIANTS`.
    seed : int
        Seed of the disturbances.
    duration : float
        Simulated time [s].
    semantics : str
        ``continuous`` or ``sampled``.
    leader : LeaderPath
    robots : ndarray, shape (n_followers, 3)
        Initial ``(x_i, y_i, theta_i)`` [m, m, rad].
    obstacles : ndarray, shape (n_obstacles, 2)
        [m]
    solver : dict
        ``rtol``, ``atol`` (continuous), ``surface_tol`` (sampled).
    disturbance_points : ndarray, shape (n_followers, 2, K), or None
        Held values of the disturbance's random part
        (:mod:`formation_model.disturbance`); ``None``: seeded draws.
    """

    name: str
    params: dict
    variants: dict
    seed: int
    duration: float
    semantics: str
    leader: LeaderPath
    robots: np.ndarray
    obstacles: np.ndarray
    solver: dict = field(default_factory=lambda: dict(SOLVER_KEYS))
    disturbance_points: np.ndarray | None = None

    @property
    def n_followers(self):
        """Number of followers."""
        return len(self.robots)

    def Delta(self):
        """``Delta_i``: as given, else ``delta_i + v_L_max T_f_bar`` (section 3.2) [m]."""
        if "Delta" in self.params:
            return list(self.params["Delta"])
        tf = T_f_bar(self.params["K_f"], self.params["rho_f"])
        return [d + self.params["v_L_max"] * tf for d in self.params["delta"]]

    def record(self):
        """Flat JSON-able run record: what a trace stores as ``trace.params``.

        Returns
        -------
        dict
            ``params`` with ``Delta`` resolved, plus ``scenario``,
            ``variants``, ``seed``, ``duration``, ``leader``, ``robots``,
            ``obstacles``, ``solver`` and ``disturbance`` (``{"points":
            nested list or None}``, read by
            :meth:`formation_model.disturbance.Disturbance.from_record`).
        """
        rec = copy.deepcopy(self.params)
        rec["Delta"] = self.Delta()
        rec.update(scenario=self.name, variants=dict(self.variants), seed=int(self.seed),
                   duration=float(self.duration), leader=self.leader.to_dict(),
                   robots=self.robots.tolist(), obstacles=self.obstacles.tolist(),
                   solver=dict(self.solver),
                   disturbance={"points": None if self.disturbance_points is None
                                else self.disturbance_points.tolist()})
        return rec


# -- loading ------------------------------------------------------------------------------


def load(source, overrides=None):
    """Load and validate a scenario.

    Parameters
    ----------
    source : str or path-like
        ``"paper"`` or a path to a TOML file.
    overrides : dict, optional
        ``NAME -> value`` applied before validation (see module docstring).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Unreadable file, unknown or missing key, out-of-domain value.
    """
    if str(source) == "paper":
        raw = paper_scenario()
    else:
        path = Path(source)
        try:
            with open(path, "rb") as fh:
                raw = tomllib.load(fh)
        except FileNotFoundError:
            raise ScenarioError("scenario", str(source), "must be 'paper' or an existing TOML file") from None
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError("scenario", str(source), f"is not valid TOML: {exc}") from None
        raw.setdefault("name", path.stem)
    return from_dict(raw, overrides)


def from_dict(raw, overrides=None):
    """Validate a raw scenario dict (the TOML schema).

    Parameters
    ----------
    raw : dict
    overrides : dict, optional

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
    """
    raw = copy.deepcopy(raw)
    for key in raw:
        if key not in _TOP:
            raise ScenarioError(key, raw[key], f"unknown key; known: {', '.join(_TOP)}")
    base = raw.pop("base", None)
    if base is not None:
        if base != "paper":
            raise ScenarioError("base", base, "the only base scenario is 'paper'")
        raw = _merge(paper_scenario(), raw)
    raw.setdefault("solver", {})
    raw.setdefault("obstacles", [])
    _apply_overrides(raw, overrides or {})
    return _validate(raw)


def _merge(base, raw):
    out = copy.deepcopy(base)
    for key, value in raw.items():
        if key in ("params", "variants", "solver") and isinstance(value, dict):
            out[key].update(value)
        else:
            out[key] = value
    return out


def parse_override(text):
    """Split one ``NAME=VALUE`` of ``--set``; VALUE is read as a TOML value.

    A VALUE that is not valid TOML (``corrected``) is taken as a string.

    Returns
    -------
    (str, object)

    Raises
    ------
    ScenarioError
        When there is no ``=``.
    """
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise ScenarioError("--set", text, "must be NAME=VALUE")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return name.strip(), parsed


def _apply_overrides(raw, overrides):
    params = raw.setdefault("params", {})
    for name, value in overrides.items():
        short = name.split(".", 1)[-1]
        if name in _TOP_OVERRIDES:
            raw[name] = value
        elif name == "disturbance.points":
            disturbance = raw.setdefault("disturbance", {})
            _require(isinstance(disturbance, dict), "disturbance", disturbance, "must be a table")
            disturbance["points"] = value
        elif name.startswith("variants.") or (name in VARIANTS):
            raw.setdefault("variants", {})[short] = value
        elif name.startswith("solver.") or name in SOLVER_KEYS:
            raw["solver"][short] = value
        elif name.removeprefix("params.") in SCALAR_PARAMS + FOLLOWER_PARAMS:
            params[name.removeprefix("params.")] = value
        else:
            known = (_TOP_OVERRIDES + ("disturbance.points",) + SCALAR_PARAMS + FOLLOWER_PARAMS
                     + tuple(VARIANTS) + tuple(SOLVER_KEYS))
            raise ScenarioError(name, value, "unknown name for --set; known: " + ", ".join(known))


# -- validation ------------------------------------------------------------------------------


def _number(fieldname, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(fieldname, value, "must be a number")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(fieldname, value, "must be finite")
    return value


def _array(fieldname, value, cols):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(fieldname, value, f"must be a list of [{cols} numbers] rows") from None
    if arr.size == 0:
        return arr.reshape(0, cols)
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise ScenarioError(fieldname, value, f"must be a list of rows of {cols} numbers")
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(fieldname, value, "must be finite")
    return arr


def _require(cond, fieldname, value, rule):
    if not cond:
        raise ScenarioError(fieldname, value, rule)


def _validate(raw):
    name = str(raw.get("name", "scenario"))
    for key in ("seed", "duration", "semantics", "params", "variants", "leader", "robots"):
        _require(key in raw, key, None, "required")
    seed = raw["seed"]
    _require(isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0, "seed", seed,
             "must be an integer >= 0")
    duration = _number("duration", raw["duration"])
    _require(duration > 0, "duration", duration, "must be > 0 s")
    _require(raw["semantics"] in _SEMANTICS, "semantics", raw["semantics"],
             f"must be one of {', '.join(_SEMANTICS)}")
    variants = raw["variants"]
    _require(isinstance(variants, dict), "variants", variants, "must be a table")
    problem = check_variants(variants)
    if problem:
        raise ScenarioError(*problem)
    solver = _validate_solver(raw["solver"])
    _require(isinstance(raw["params"], dict), "params", raw["params"], "must be a table")
    robots = _robots(raw["robots"], raw["params"])
    n = len(robots)
    _require(n >= 1, "robots", raw["robots"], "at least one follower is needed")
    obstacles = _array("obstacles", raw["obstacles"], 2)
    points = _disturbance_points(raw.get("disturbance", {}), n)
    params = _validate_params(raw["params"], n, len(obstacles), points)
    leader = _leader(raw["leader"], params)
    _check_placement(leader, robots, obstacles)
    return Scenario(name, params, dict(variants), int(seed), duration, raw["semantics"], leader,
                    robots, obstacles, solver, points)


def _disturbance_points(value, n):
    """Shape of ``[disturbance] points``; their range is checked with the params."""
    _require(isinstance(value, dict), "disturbance", value, "must be a table")
    for key in value:
        _require(key in _DISTURBANCE_KEYS, f"disturbance.{key}", value[key],
                 f"unknown key; known: {', '.join(_DISTURBANCE_KEYS)}")
    if "points" not in value:
        return None
    try:
        pts = np.asarray(value["points"], dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError("disturbance.points", value["points"],
                            f"must be nested lists of numbers of shape ({n}, 2, K)") from None
    _require(pts.ndim == 3 and pts.shape[:2] == (n, 2) and pts.shape[2] >= 1, "disturbance.points",
             value["points"], f"must have shape (n_followers = {n}, 2 channels, K >= 1 values), "
             f"got {pts.shape}")
    _require(bool(np.all(np.isfinite(pts))), "disturbance.points", value["points"], "must be finite")
    return pts


def _validate_solver(solver):
    _require(isinstance(solver, dict), "solver", solver, "must be a table")
    out = dict(SOLVER_KEYS)
    for key, value in solver.items():
        _require(key in SOLVER_KEYS, f"solver.{key}", value, f"unknown key; known: {', '.join(SOLVER_KEYS)}")
        out[key] = _number(f"solver.{key}", value)
    _require(out["rtol"] > 0, "solver.rtol", out["rtol"], "must be > 0")
    _require(out["atol"] > 0, "solver.atol", out["atol"], "must be > 0")
    _require(out["surface_tol"] >= 0, "solver.surface_tol", out["surface_tol"], "must be >= 0")
    return out


def _validate_params(raw, n, n_obstacles, points=None):
    _require(isinstance(raw, dict), "params", raw, "must be a table")
    known = SCALAR_PARAMS + FOLLOWER_PARAMS + _COUNTS
    for key in raw:
        _require(key in known, f"params.{key}", raw[key], f"unknown parameter; known: {', '.join(known)}")
    p = {}
    for key in SCALAR_PARAMS:
        _require(key in raw, f"params.{key}", None, "required")
        p[key] = _number(f"params.{key}", raw[key])
    for key in FOLLOWER_PARAMS:
        if key not in raw:
            _require(key == "Delta", f"params.{key}", None, "required (one value per follower)")
            continue
        value = raw[key]
        if isinstance(value, list):
            _require(len(value) == n, f"params.{key}", value,
                     f"needs one value per follower ({n}), got {len(value)}")
            p[key] = [_number(f"params.{key}[{i}]", v) for i, v in enumerate(value)]
        else:
            p[key] = [_number(f"params.{key}", value)] * n
    for key, actual in zip(_COUNTS, (n, n_obstacles)):
        if key in raw:
            _require(raw[key] == actual, f"params.{key}", raw[key],
                     f"must equal the number given by the scenario ({actual})")
    p["n_followers"], p["n_obstacles"] = n, n_obstacles

    def rule(key, cond, text):
        _require(cond, f"params.{key}", p[key], text)

    rule("d_min", p["d_min"] > -1.0, "must be > -1 (eq. 1: -1 < d_min <= d_max)")
    rule("d_max", p["d_max"] >= p["d_min"], f"must be >= d_min = {p['d_min']} (eq. 1)")
    for key in ("v_L_max", "omega_L_max", "v_max", "omega_max", "K_f", "rho_f", "rho_1", "rho_rdv",
                "K_rdv", "rho_2", "alpha", "beta", "rand_hold", "t_s"):
        rule(key, p[key] > 0, "must be > 0")
    for key in ("eta_bar", "rand_amp", "meeting_band"):
        rule(key, p[key] >= 0, "must be >= 0")
    rule("v_L_max", p["v_L_max"] <= p["v_max"], f"must be <= v_max = {p['v_max']} (section 2)")
    rule("omega_L_max", p["omega_L_max"] <= p["omega_max"],
         f"must be <= omega_max = {p['omega_max']} (section 2)")
    rule("kappa", 0 < p["kappa"] < 1, "must satisfy 0 < kappa < 1 (eq. 13)")
    rule("k", 0 < p["k"] < 1, "must satisfy 0 < k < 1 (eq. 19)")
    rule("delta_max", p["delta_max"] > p["delta_min"], f"must be > delta_min = {p['delta_min']}")
    # eq. 16 divides by d_max - d_min; a zero-width box makes it meaningless.
    rule("d_max", p["d_max"] > p["d_min"], f"must be > d_min = {p['d_min']} (eq. 14/16 gain)")
    if points is not None:
        _check_points(points, p)
    else:
        _check_disturbance_range(p)
    for i in range(n):
        def rule_i(key, cond, text):
            _require(cond, f"params.{key}[{i}]", p[key][i], text)
        rule_i("lambda", p["lambda"][i] > 0, "must be > 0")
        rule_i("lambda", p["lambda"][i] < p["Lambda"][i],
               f"must be < Lambda[{i}] = {p['Lambda'][i]} (section 3: lambda_i < Lambda_i)")
        _require(p["meeting_band"] < p["lambda"][i], "params.meeting_band", p["meeting_band"],
                 f"must be < lambda[{i}] = {p['lambda'][i]} (the fading band lies inside the radius)")
        rule_i("delta", p["delta"][i] > 0, "must be > 0")
        rule_i("delta_tilde", p["delta_tilde"][i] > p["delta"][i],
               f"must be > delta[{i}] = {p['delta'][i]} (zeta of section 3.2)")
        if "Delta" in p:
            rule_i("Delta", p["Delta"][i] > p["delta"][i],
                   f"must be > delta[{i}] = {p['delta'][i]} (section 3: delta_i < Delta_i)")
    return p


def _check_disturbance_range(p):
    """Eq. 1's box must contain the seeded disturbance's whole range (nothing is clipped)."""
    lo, hi = disturbance_range(p["chi"], p["rand_amp"])
    _require(lo >= p["d_min"], "params.chi", p["chi"],
             f"the disturbance chi*sin(t) + rand_amp*U reaches {lo:g} < d_min = {p['d_min']} "
             "(nothing is clipped; eq. 1 needs d >= d_min)")
    _require(hi <= p["d_max"], "params.rand_amp" if p["rand_amp"] else "params.chi",
             p["rand_amp"] if p["rand_amp"] else p["chi"],
             f"the disturbance chi*sin(t) + rand_amp*U reaches {hi:g} > d_max = {p['d_max']} "
             "(nothing is clipped; eq. 1 needs d <= d_max)")


def _check_points(points, p):
    """Every control point keeps ``chi sin(t) + point`` in eq. 1's box (nothing is clipped)."""
    lo, hi = points_range(p["chi"], p["d_min"], p["d_max"])
    bad = np.argwhere((points < lo) | (points > hi))
    if len(bad):
        i, k, m = bad[0]
        raise ScenarioError(f"disturbance.points[{i}][{k}][{m}]", float(points[i, k, m]),
                            f"must lie in [d_min + |chi|, d_max - |chi|] = [{lo:g}, {hi:g}] so that "
                            f"chi*sin(t) + point stays in [d_min, d_max] (eq. 1; nothing is clipped)")


def _robots(value, params):
    if isinstance(value, dict):
        for key in value:
            _require(key in ("random", "r_min", "r_max", "placement_seed"), f"robots.{key}", value[key],
                     "unknown key; known: random, r_min, r_max, placement_seed")
        count = value.get("random")
        _require(isinstance(count, int) and not isinstance(count, bool) and count >= 1, "robots.random",
                 count, "must be an integer >= 1 (number of followers)")
        r_min = _number("robots.r_min", value.get("r_min", 1.5))
        r_max = _number("robots.r_max", value.get("r_max", 3.0))
        _require(0 < r_min < r_max, "robots.r_max", r_max, f"must satisfy 0 < r_min ({r_min}) < r_max")
        seed = value.get("placement_seed", 0)
        _require(isinstance(seed, int) and seed >= 0, "robots.placement_seed", seed, "must be an integer >= 0")
        return _random_placement(count, r_min, r_max, seed, params)
    return _array("robots", value, 3)


def _random_placement(count, r_min, r_max, seed, params):
    """Followers uniform in an annulus around the origin, headings uniform.

    Draws closer than the largest ``Lambda`` to an earlier robot are redrawn,
    so that a random placement does not start in avoidance.
    """
    lam = params.get("Lambda", 0.0)
    sep = max(lam) if isinstance(lam, list) else float(lam)
    rng = np.random.default_rng(seed)
    pts = [np.zeros(2)]
    out = []
    for _ in range(1000 * count):
        r, a, th = rng.uniform(r_min, r_max), rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi)
        q = np.array([r * math.cos(a), r * math.sin(a)])
        if all(np.hypot(*(q - o)) > sep for o in pts):
            pts.append(q)
            out.append((q[0], q[1], th))
            if len(out) == count:
                return np.array(out)
    raise ScenarioError("robots.random", count, f"cannot place {count} followers in the annulus "
                        f"[{r_min}, {r_max}] m at least {sep} m apart")


def _leader(value, params):
    _require(isinstance(value, dict), "leader", value, "must be a table")
    if "waypoints" in value:
        for key in value:
            _require(key in ("waypoints", "speed", "turn_rate", "theta0"), f"leader.{key}", value[key],
                     "unknown key; known: waypoints, speed, turn_rate, theta0")
        pts = _array("leader.waypoints", value["waypoints"], 2)
        _require(len(pts) >= 2, "leader.waypoints", value["waypoints"], "needs at least two points")
        _require(np.all(np.hypot(*np.diff(pts, axis=0).T) > 0), "leader.waypoints", value["waypoints"],
                 "consecutive waypoints must differ")
        speed = _number("leader.speed", value.get("speed"))
        turn = _number("leader.turn_rate", value.get("turn_rate"))
        _require(0 < speed <= params["v_L_max"], "leader.speed", speed,
                 f"must satisfy 0 < speed <= v_L_max = {params['v_L_max']}")
        _require(0 < turn <= params["omega_L_max"], "leader.turn_rate", turn,
                 f"must satisfy 0 < turn_rate <= omega_L_max = {params['omega_L_max']}")
        theta0 = value.get("theta0")
        return LeaderPath.from_waypoints(pts, speed, turn,
                                         None if theta0 is None else _number("leader.theta0", theta0))
    for key in value:
        _require(key in ("start", "segments"), f"leader.{key}", value[key],
                 "unknown key; known: start, segments (or waypoints, speed, turn_rate, theta0)")
    _require("segments" in value, "leader.segments", None, "required (or give leader.waypoints)")
    start = np.asarray(value.get("start", [0.0, 0.0, 0.0]), dtype=float)
    _require(start.shape == (3,) and np.all(np.isfinite(start)), "leader.start", value.get("start"),
             "must be [x, y, theta]")
    seg = _array("leader.segments", value["segments"], 3)
    _require(len(seg) >= 1, "leader.segments", value["segments"], "needs at least one segment")
    for m, (dur, v, w) in enumerate(seg):
        _require(dur > 0, f"leader.segments[{m}]", seg[m].tolist(), "duration must be > 0 s")
        _require(0 <= v <= params["v_L_max"], f"leader.segments[{m}]", seg[m].tolist(),
                 f"v_L must satisfy 0 <= v_L <= v_L_max = {params['v_L_max']} (section 2)")
        _require(abs(w) <= params["omega_L_max"], f"leader.segments[{m}]", seg[m].tolist(),
                 f"|omega_L| must be <= omega_L_max = {params['omega_L_max']}")
    return LeaderPath(start, seg)


def _check_placement(leader, robots, obstacles):
    """Refuse robots (leader included) or obstacles starting on top of each other."""
    pts = np.vstack(([leader.start[:2]], robots[:, :2], obstacles))
    names = ["leader"] + [f"robots[{i}]" for i in range(len(robots))] + \
        [f"obstacles[{j}]" for j in range(len(obstacles))]
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    # Obstacle-obstacle coincidences are harmless (two obstacles at one place).
    n_r = 1 + len(robots)
    d[n_r:, n_r:] = np.inf
    i, j = np.unravel_index(np.argmin(d), d.shape)
    _require(d[i, j] > 1e-9, names[max(i, j)], pts[max(i, j)].tolist(),
             f"starts on top of {names[min(i, j)]} (positions must differ)")


# -- writing and perturbing -------------------------------------------------------------------


def to_raw(sc):
    """The raw scenario dict (TOML schema, no ``base``) of a validated scenario.

    Random placements and waypoint leaders are written out as what they
    produced (explicit robots, leader segments), so :func:`from_dict` of the
    result gives a scenario with the same :meth:`Scenario.record`.

    Parameters
    ----------
    sc : Scenario

    Returns
    -------
    dict
        A fresh dict of plain Python values.
    """
    params = {key: float(sc.params[key]) for key in SCALAR_PARAMS}
    for key in FOLLOWER_PARAMS:
        if key in sc.params:
            params[key] = [float(v) for v in sc.params[key]]
    leader = sc.leader.to_dict()
    raw = {"name": sc.name, "seed": int(sc.seed), "duration": float(sc.duration),
           "semantics": sc.semantics, "robots": sc.robots.tolist(), "obstacles": sc.obstacles.tolist(),
           "params": params, "variants": dict(sc.variants),
           "leader": {"start": [float(v) for v in leader["start"]],
                      "segments": [[float(v) for v in row] for row in leader["segments"]]},
           "solver": {key: float(value) for key, value in sc.solver.items()}}
    if sc.disturbance_points is not None:
        raw["disturbance"] = {"points": sc.disturbance_points.tolist()}
    return raw


def _toml_value(value):
    """One TOML value: finite floats by ``repr`` (shortest round-trip), strings as basic strings."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write the non-finite number {value!r} in a scenario")
        return repr(value)
    if isinstance(value, str):
        # A JSON string without \u escapes of astral characters is a valid TOML basic string.
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as TOML")


def to_toml(sc):
    """A TOML document that :func:`load` reads back into the same scenario.

    Parameters
    ----------
    sc : Scenario

    Returns
    -------
    str
        ``load(path)`` of the text written to ``path`` gives a scenario whose
        :meth:`Scenario.record` equals ``sc.record()`` (floats are written
        with ``repr``, which round-trips exactly).
    """
    raw = to_raw(sc)
    lines = [f"# scenario {sc.name!r}, written by formation_model.scenario.to_toml"]
    tables = []
    for key, value in raw.items():
        if isinstance(value, dict):
            tables.append((key, value))
        else:
            lines.append(f"{key} = {_toml_value(value)}")
    for key, table in tables:
        lines.append(f"\n[{key}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in table.items())
    return "\n".join(lines) + "\n"


def dump(sc, path):
    """Write :func:`to_toml` of ``sc`` to ``path`` atomically.

    Returns
    -------
    pathlib.Path
    """
    return atomic_write_text(path, to_toml(sc))


def with_overrides(sc, overrides):
    """A new scenario: ``sc`` with ``overrides`` applied and validated like any scenario.

    Parameters
    ----------
    sc : Scenario
    overrides : dict
        ``NAME -> value`` as for :func:`load` (parameters, variants,
        ``solver.*``, ``seed``, ``duration``, ``semantics``, ``robots``,
        ``obstacles``, ``disturbance.points``).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        When the perturbed scenario is invalid.
    """
    return from_dict(to_raw(sc), overrides)
