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

Without ``base``, every parameter must be given. Unknown keys (all of them
at once), missing keys and physically meaningless values raise
:class:`ScenarioError`, which names the field, the value and the rule; a
value that merely violates one of the paper's conditions (``kappa < 1``,
``lambda_i < Lambda_i``, ...) is accepted and reported by ``formation
check`` with its margin (the two lists: :func:`_validate_params`).
Placements that are allowed but probably not meant are listed in
:attr:`Scenario.warnings`. ``overrides`` (the CLI's ``--set NAME=VALUE``) name a
parameter, a variant (``denominator`` or ``variants.denominator``), a solver
option (``solver.rtol``), ``seed``, ``duration``, ``semantics``, ``robots``,
``obstacles`` or ``disturbance.points``, and pass the same validation.

A scenario is written back with :func:`to_toml` / :func:`dump` (``load`` of
the file gives a scenario with the same :meth:`Scenario.record`), and a
perturbed copy of a scenario is made with :func:`with_overrides`, which
validates it like any scenario.

The module holds the schema and its validation. Reading and writing TOML
text is :mod:`formation_model.scenario_toml`, where the robots start (random
placement, the placement rules) :mod:`formation_model.placement`, and the
error with its checking primitives :mod:`formation_model.scenario_checks`;
their public names are importable from here too.

References
----------
Guerra et al. 2015, sections 2-4; docs/interfaces.md (parameter keys).
"""

import copy
import math
import tomllib
from dataclasses import dataclass, field

import numpy as np

from hybrid.atomic import atomic_write_text

from . import scenario_toml
from .constants import Delta, T_f_bar
from .disturbance import disturbance_range, points_range
from .leader import LeaderPath
from .paper import paper_scenario
from .placement import COINCIDENT_FRACTION, check_placement, parse_robots
from .scenario_checks import RULE_RTOL, ScenarioError, _array, _le, _number, _require, _unknown_keys
from .scenario_toml import toml_text
from .variants import VARIANTS, check_variants

__all__ = ["Scenario", "ScenarioError", "load", "from_dict", "parse_override", "toml_text", "T_f_bar",
           "to_raw", "to_toml", "dump", "with_overrides", "validate_record", "RECORD_KEYS",
           "RULE_RTOL", "COINCIDENT_FRACTION", "SOLVER_RANGES",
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
#: Sane ranges of the solver options: ``(low, high, why)``. ``rtol`` below
#: 100 eps is raised silently by scipy's ``solve_ivp``; above 1e-2 the error
#: control no longer resolves the hysteresis bands (0.2 m in ``paper``).
#: ``atol`` applies to positions [m] and angles [rad]: above 1e-2 a step may
#: err by a centimetre. ``surface_tol`` is ``|s| <= tol`` for a surface such
#: as ``eps_f`` [rad]: above 0.1 rad "eps_f = 0" would accept headings off by
#: more than 5 degrees.
SOLVER_RANGES = {"rtol": (100 * 2.220446049250313e-16, 1e-2, "scipy floor 100 eps .. 1e-2"),
                 "atol": (0.0, 1e-2, "0 < atol <= 1e-2 (m, rad)"),
                 "surface_tol": (0.0, 0.1, "0 <= surface_tol <= 0.1 (rad)")}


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
    warnings : list of str
        What is allowed but probably not meant: robots starting within
        ``lambda`` of each other or of an obstacle, an obstacle within
        ``lambda`` of the leader's path (issue 11). Also in :meth:`record`.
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
    warnings: list = field(default_factory=list)

    @property
    def n_followers(self):
        """Number of followers."""
        return len(self.robots)

    def Delta(self):
        """``Delta_i``: as given, else ``delta_i + v_L_max T_f_bar`` (section 3.2) [m]."""
        if "Delta" in self.params:
            return list(self.params["Delta"])
        p = self.params
        return [Delta(d, p["v_L_max"], p["K_f"], p["rho_f"]) for d in p["delta"]]

    def record(self):
        """Flat JSON-able run record: what a trace stores as ``trace.params``.

        Returns
        -------
        dict
            ``params`` with ``Delta`` resolved, plus ``scenario``,
            ``variants``, ``seed``, ``duration``, ``semantics``, ``leader``, ``robots``,
            ``obstacles``, ``solver`` and ``disturbance`` (``{"points":
            nested list or None}``, read by
            :meth:`formation_model.disturbance.Disturbance.from_record`)
            and ``warnings``.
        """
        rec = copy.deepcopy(self.params)
        rec["Delta"] = self.Delta()
        rec.update(scenario=self.name, variants=dict(self.variants), seed=int(self.seed),
                   duration=float(self.duration), semantics=self.semantics, leader=self.leader.to_dict(),
                   robots=self.robots.tolist(), obstacles=self.obstacles.tolist(),
                   solver=dict(self.solver),
                   disturbance={"points": None if self.disturbance_points is None
                                else self.disturbance_points.tolist()},
                   warnings=list(self.warnings))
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
        raw = scenario_toml.read(source)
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
    _require(isinstance(raw, dict), "scenario", raw, "must be a table")
    raw = copy.deepcopy(raw)
    _all_unknown(raw, overrides or {})
    _unknown_keys("", raw, _TOP)
    base = raw.pop("base", None)
    if base is not None:
        if base != "paper":
            raise ScenarioError("base", base, "the only base scenario is 'paper'")
        raw = _merge(paper_scenario(), raw)
    raw.setdefault("solver", {})
    raw.setdefault("obstacles", [])
    _apply_overrides(raw, overrides or {})
    try:
        return _validate(raw)
    except ScenarioError as exc:
        if base is None and exc.rule.startswith("required"):
            raise ScenarioError(exc.field, exc.value, exc.rule + "; without base every value must be "
                                "given: base = \"paper\" (first line) is the usual start") from None
        raise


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


def _override_target(name, value):
    """``(table, key)`` an override name sets: table ``None`` for a top-level entry."""
    short = name.split(".", 1)[-1]
    if name in _TOP_OVERRIDES:
        return None, name
    if name == "disturbance.points":
        return "disturbance", "points"
    if name.startswith("variants.") or name in VARIANTS:
        return "variants", short
    if name.startswith("solver.") or name in SOLVER_KEYS:
        return "solver", short
    if name.removeprefix("params.") in SCALAR_PARAMS + FOLLOWER_PARAMS:
        return "params", name.removeprefix("params.")
    known = (_TOP_OVERRIDES + ("disturbance.points",) + SCALAR_PARAMS + FOLLOWER_PARAMS
             + tuple(VARIANTS) + tuple(SOLVER_KEYS))
    raise ScenarioError(name, value, "unknown name for --set; known: " + ", ".join(known))


def _apply_overrides(raw, overrides):
    seen = {}
    for name, value in overrides.items():
        table, key = _override_target(name, value)
        if (table, key) in seen:
            raise ScenarioError(name, value, f"sets the same entry as {seen[table, key]}; give it once")
        seen[table, key] = name
        if table is None:
            raw[key] = value
            continue
        target = raw.setdefault(table, {})
        _require(isinstance(target, dict), table, target, "must be a table")
        target[key] = value


# -- validation ------------------------------------------------------------------------------


#: Tables whose keys are known in advance, and those keys: their unknown keys
#: are refused together, with the unknown ``--set`` names (each table's own
#: check names only its own).
def _known_keys():
    return {"params": SCALAR_PARAMS + FOLLOWER_PARAMS + _COUNTS, "variants": tuple(VARIANTS),
            "solver": tuple(SOLVER_KEYS), "disturbance": _DISTURBANCE_KEYS}


def _all_unknown(raw, overrides):
    """Refuse every unknown key of the known tables and every unknown ``--set`` name at once.

    A TOML with ``[params] bogus`` and ``[variants] denominatr``, or a command
    line with two misspelt ``--set``, is reported in one error naming them all
    (the per-table checks stop at their own table).
    """
    bad = {key: value for key, value in raw.items() if key not in _TOP}
    known = _known_keys()
    for table, keys in known.items():
        value = raw.get(table)
        if isinstance(value, dict):
            bad.update({f"{table}.{key}": v for key, v in value.items() if key not in keys})
    for name, value in overrides.items():
        try:
            _override_target(name, value)
        except ScenarioError:
            bad[name] = value
    if len(bad) < 2:
        return  # none, or one: the check where it belongs names it with its own known keys
    tables = sorted({name.split(".", 1)[0] for name in bad if "." in name and name.split(".", 1)[0] in known})
    listed = "; ".join(f"{t}: {', '.join(known[t])}" for t in tables)
    if any(key not in _TOP for key in raw):
        listed += ("; " if listed else "") + "top level: " + ", ".join(_TOP)
    if any(name in overrides for name in bad):
        targets = (_TOP_OVERRIDES + ("disturbance.points",) + SCALAR_PARAMS + FOLLOWER_PARAMS + tuple(VARIANTS)
                   + tuple(SOLVER_KEYS))
        listed += ("; " if listed else "") + "--set: " + ", ".join(targets)
    raise ScenarioError(", ".join(bad), bad, f"unknown keys; known: {listed}")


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
    robots = parse_robots(raw["robots"], raw["params"])
    n = len(robots)
    _require(n >= 1, "robots", raw["robots"], "at least one follower is needed")
    obstacles = _array("obstacles", raw["obstacles"], 2)
    points = _disturbance_points(raw.get("disturbance", {}), n)
    params = _validate_params(raw["params"], n, len(obstacles), points, variants)
    leader = _leader(raw["leader"], params)
    warnings = check_placement(leader, robots, obstacles, params["lambda"], duration)
    return Scenario(name, params, dict(variants), int(seed), duration, raw["semantics"], leader,
                    robots, obstacles, solver, points, warnings)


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
    """Solver options within :data:`SOLVER_RANGES` (refused outside: results would change)."""
    _require(isinstance(solver, dict), "solver", solver, "must be a table")
    _unknown_keys("solver.", solver, tuple(SOLVER_KEYS))
    out = dict(SOLVER_KEYS)
    for key, value in solver.items():
        out[key] = _number(f"solver.{key}", value)
    lo, hi, text = SOLVER_RANGES["rtol"]
    _require(lo <= out["rtol"] <= hi, "solver.rtol", out["rtol"], f"must satisfy {text}")
    lo, hi, text = SOLVER_RANGES["atol"]
    _require(lo < out["atol"] <= hi, "solver.atol", out["atol"], f"must satisfy {text}")
    lo, hi, text = SOLVER_RANGES["surface_tol"]
    _require(lo <= out["surface_tol"] <= hi, "solver.surface_tol", out["surface_tol"], f"must satisfy {text}")
    return out


def _validate_params(raw, n, n_obstacles, points=None, variants=None):
    """Types, lengths and the rules without which a run means nothing.

    Two lists of rules (issue 8: ``check`` reports, the scenario refuses only
    the meaningless):

    *Refused here* (:class:`ScenarioError`), because a run would be
    meaningless or undefined:

    - every value a finite number, per-follower lists of length ``n``;
    - ``d_min > -1`` (eq. 1: the input gain ``1 + d`` must stay positive) and
      ``d_min <= d_max`` (a non-empty box); ``d_min < 1`` with the ``literal``
      denominator (eq. 10/12 divide by ``1 - d_min``); ``d_max > d_min`` with
      ``rendezvous_omega = eq16`` (eq. 16 divides by ``d_max - d_min``);
    - bounds of magnitudes: ``v_max > 0``, ``omega_max > 0`` (saturations),
      ``v_L_max >= 0``, ``omega_L_max >= 0``, ``eta_bar >= 0``,
      ``rand_amp >= 0``, ``meeting_band >= 0``;
    - run settings without a paper condition: ``t_s > 0``, ``rand_hold > 0``,
      differentiator gains ``alpha > 0``, ``beta > 0``;
    - ``K_f > 0`` and ``rho_f > 0`` when ``Delta`` is not given (it is then
      ``delta + v_L_max T_f_bar`` and ``T_f_bar`` needs them), and
      ``T_f_bar`` finite in floating point;
    - radii ``delta, lambda, Lambda > 0`` (and ``Delta > 0`` when given);
      ``meeting_band < lambda_i`` (the fading band lies inside the radius);
    - the disturbance stays in ``[d_min, d_max]`` (nothing is clipped).

    *Reported by ``formation check``* with their margins (exit 1), accepted
    here: ``v_L_max <= v_max``, ``omega_L_max <= omega_max``, the positivity
    of ``rho_1, rho_rdv, K_rdv, rho_2`` (and of ``K_f, rho_f`` when ``Delta``
    is given), ``0 < kappa < 1``, ``0 < k < 1``, ``lambda_i < Lambda_i``,
    ``delta_i < Delta_i``, ``delta_i < delta_tilde_i``, ``delta_min < delta_i
    < delta_max`` and every other condition of :mod:`proofs.conditions`.
    """
    _require(isinstance(raw, dict), "params", raw, "must be a table")
    variants = variants or {}
    known = SCALAR_PARAMS + FOLLOWER_PARAMS + _COUNTS
    _unknown_keys("params.", raw, known)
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

    rule("d_min", p["d_min"] > -1.0, "must be > -1 (eq. 1: the input gain 1 + d must stay positive)")
    rule("d_max", _le(p["d_min"], p["d_max"]), f"must be >= d_min = {p['d_min']} (eq. 1: a non-empty box)")
    if variants.get("denominator") == "literal":
        rule("d_min", p["d_min"] < 1.0, "must be < 1 with denominator = literal (eq. 10/12 divide by 1 - d_min)")
    if variants.get("rendezvous_omega") == "eq16":
        rule("d_max", p["d_max"] > p["d_min"],
             f"must be > d_min = {p['d_min']} with rendezvous_omega = eq16 (eq. 16 divides by d_max - d_min)")
    for key in ("v_max", "omega_max", "rand_hold", "t_s", "alpha", "beta"):
        rule(key, p[key] > 0, "must be > 0")
    for key in ("v_L_max", "omega_L_max", "eta_bar", "rand_amp", "meeting_band"):
        rule(key, p[key] >= 0, "must be >= 0 (a bound of a magnitude)")
    if "Delta" not in raw:
        for key in ("K_f", "rho_f"):
            rule(key, p[key] > 0, "must be > 0 when Delta is not given (Delta = delta + v_L_max T_f_bar, "
                 "T_f_bar = ln(1 + K_f pi/rho_f)/K_f)")
        rule("K_f", math.isfinite(T_f_bar(p["K_f"], p["rho_f"])),
             f"gives a non-finite T_f_bar = ln(1 + K_f pi/rho_f)/K_f with rho_f = {p['rho_f']} "
             "(K_f pi/rho_f overflows); give Delta or a smaller K_f")
    if points is not None:
        _check_points(points, p)
    else:
        _check_disturbance_range(p)
    for i in range(n):
        def rule_i(key, cond, text):
            _require(cond, f"params.{key}[{i}]", p[key][i], text)
        for key in ("delta", "lambda", "Lambda") + (("Delta",) if "Delta" in p else ()):
            rule_i(key, p[key][i] > 0, "must be > 0 (a radius)")
        _require(p["meeting_band"] < p["lambda"][i], "params.meeting_band", p["meeting_band"],
                 f"must be < lambda[{i}] = {p['lambda'][i]} (the fading band lies inside the radius)")
    return p


def _check_disturbance_range(p):
    """Eq. 1's box must contain the seeded disturbance's whole range (nothing is clipped)."""
    lo, hi = disturbance_range(p["chi"], p["rand_amp"])
    _require(_le(p["d_min"], lo), "params.chi", p["chi"],
             f"the disturbance chi*sin(t) + rand_amp*U reaches {lo:g} < d_min = {p['d_min']} "
             "(nothing is clipped; eq. 1 needs d >= d_min)")
    _require(_le(hi, p["d_max"]), "params.rand_amp" if p["rand_amp"] else "params.chi",
             p["rand_amp"] if p["rand_amp"] else p["chi"],
             f"the disturbance chi*sin(t) + rand_amp*U reaches {hi:g} > d_max = {p['d_max']} "
             "(nothing is clipped; eq. 1 needs d <= d_max)")


def _check_points(points, p):
    """Every control point keeps ``chi sin(t) + point`` in eq. 1's box (nothing is clipped)."""
    lo, hi = points_range(p["chi"], p["d_min"], p["d_max"])
    slack = RULE_RTOL * max(abs(lo), abs(hi))
    bad = np.argwhere((points < lo - slack) | (points > hi + slack))
    if len(bad):
        i, k, m = bad[0]
        raise ScenarioError(f"disturbance.points[{i}][{k}][{m}]", float(points[i, k, m]),
                            f"must lie in [d_min + |chi|, d_max - |chi|] = [{lo:g}, {hi:g}] so that "
                            f"chi*sin(t) + point stays in [d_min, d_max] (eq. 1; nothing is clipped)")


def _leader(value, params):
    _require(isinstance(value, dict), "leader", value, "must be a table")
    if "waypoints" in value:
        _unknown_keys("leader.", value, ("waypoints", "speed", "turn_rate", "theta0"))
        pts = _array("leader.waypoints", value["waypoints"], 2)
        _require(len(pts) >= 2, "leader.waypoints", value["waypoints"], "needs at least two points")
        _require(np.all(np.hypot(*np.diff(pts, axis=0).T) > 0), "leader.waypoints", value["waypoints"],
                 "consecutive waypoints must differ")
        speed = _number("leader.speed", value.get("speed"))
        turn = _number("leader.turn_rate", value.get("turn_rate"))
        _require(0 < speed and _le(speed, params["v_L_max"]), "leader.speed", speed,
                 f"must satisfy 0 < speed <= v_L_max = {params['v_L_max']}")
        _require(0 < turn and _le(turn, params["omega_L_max"]), "leader.turn_rate", turn,
                 f"must satisfy 0 < turn_rate <= omega_L_max = {params['omega_L_max']}")
        theta0 = value.get("theta0")
        return LeaderPath.from_waypoints(pts, speed, turn,
                                         None if theta0 is None else _number("leader.theta0", theta0))
    _unknown_keys("leader.", value, ("start", "segments"))
    _require("segments" in value, "leader.segments", None, "required (or give leader.waypoints)")
    start = np.asarray(value.get("start", [0.0, 0.0, 0.0]), dtype=float)
    _require(start.shape == (3,) and np.all(np.isfinite(start)), "leader.start", value.get("start"),
             "must be [x, y, theta]")
    seg = _array("leader.segments", value["segments"], 3)
    _require(len(seg) >= 1, "leader.segments", value["segments"], "needs at least one segment")
    for m, (dur, v, w) in enumerate(seg):
        _require(dur > 0, f"leader.segments[{m}]", seg[m].tolist(), "duration must be > 0 s")
        _require(0 <= v and _le(v, params["v_L_max"]), f"leader.segments[{m}]", seg[m].tolist(),
                 f"v_L must satisfy 0 <= v_L <= v_L_max = {params['v_L_max']} (section 2)")
        _require(_le(abs(w), params["omega_L_max"]), f"leader.segments[{m}]", seg[m].tolist(),
                 f"|omega_L| must be <= omega_L_max = {params['omega_L_max']}")
    return LeaderPath(start, seg)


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
    return toml_text(to_raw(sc), f"scenario {sc.name!r}, written by formation_model.scenario.to_toml")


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


#: Entries of a run record (:meth:`Scenario.record`) without which the model
#: cannot be rebuilt from a trace. ``semantics``, ``disturbance`` and
#: ``warnings`` are optional (records written before they existed).
RECORD_KEYS = SCALAR_PARAMS + FOLLOWER_PARAMS + _COUNTS + (
    "scenario", "variants", "seed", "duration", "leader", "robots", "obstacles", "solver")


def validate_record(record, semantics=None):
    """Validate a run record read from a trace (``trace.params``) like a scenario.

    Parameters
    ----------
    record : dict
        What :meth:`Scenario.record` wrote.
    semantics : str, optional
        The trace's semantics, used when the record has none (older records).

    Returns
    -------
    Scenario
        The scenario the record describes (``Delta`` as recorded).

    Raises
    ------
    ScenarioError
        ``record.KEY`` for every missing entry at once, else the first rule
        a value breaks, named as in a scenario file.
    """
    _require(isinstance(record, dict), "record", type(record).__name__, "must be a dict (trace.params)")
    missing = [key for key in RECORD_KEYS if key not in record]
    if record.get("semantics", semantics) is None:
        missing.append("semantics")
    if missing:
        raise ScenarioError(", ".join(f"record.{key}" for key in missing), None,
                            "required by the model; the trace's parameter record lacks "
                            f"{'them' if len(missing) > 1 else 'it'} (written elsewhere or by an older version)")
    raw = {"name": record["scenario"], "seed": record["seed"], "duration": record["duration"],
           "semantics": record.get("semantics", semantics),
           "params": {key: record[key] for key in SCALAR_PARAMS + FOLLOWER_PARAMS + _COUNTS},
           "variants": record["variants"], "leader": record["leader"], "robots": record["robots"],
           "obstacles": record["obstacles"], "solver": record["solver"]}
    points = (record.get("disturbance") or {}).get("points")
    if points is not None:
        raw["disturbance"] = {"points": points}
    return from_dict(raw)
