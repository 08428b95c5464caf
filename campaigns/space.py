"""Perturbation spaces: how a campaign varies a scenario.

A space is parsed from the ``--perturb`` / ``--over`` specifications of the
campaign commands:

===================  ==========================================================
spec                 meaning
===================  ==========================================================
``seed``             the disturbance seed of each run is drawn (the default of
                     ``formation ensemble``); no coordinate of the point
``poses=M``          initial positions ``x_i, y_i`` uniform in ``+- M`` [m]
                     around the scenario's (coordinates ``dx_i``, ``dy_i``)
``headings=A``       initial headings ``theta_i`` uniform in ``+- A`` [rad]
                     (coordinates ``dtheta_i``)
``NAME=LO:HI``       the scenario parameter ``NAME`` uniform in ``[LO, HI]``;
                     a per-follower parameter takes one value for all
                     followers; both ends validated like a scenario; not
                     ``t_s`` (:data:`FIXED_GRID`: one time grid per campaign)
``disturbance=K``    falsification only: the random part of section 4's
                     disturbance as ``K`` held values per follower and channel
                     (coordinates ``d1_i_m``, ``d2_i_m``), each within
                     :func:`formation_model.disturbance.points_range`
===================  ==========================================================

A point of the space is a float array of :attr:`Space.dimension`
coordinates in those units; :meth:`Space.from_unit` maps the unit cube onto
it (optimizers work on ``[0, 1]^d``). :meth:`Space.apply` turns a point into
a validated :class:`formation_model.Scenario`.

References
----------
Guerra et al. 2015, eq. 1 (disturbance box), section 4 (disturbance model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formation_model import scenario as scenario_mod
from formation_model.disturbance import points_range
from formation_model.scenario import FOLLOWER_PARAMS, SCALAR_PARAMS, ScenarioError

__all__ = ["Dimension", "Space", "SpaceError", "parse_space", "SEED_SPEC", "parse_range", "FIXED_GRID",
           "FIXED_GRID_RULE"]

#: The spec that draws a disturbance seed per run.
SEED_SPEC = "seed"
#: Largest ``K`` of ``disturbance=K``: a point has ``2 n_followers K``
#: coordinates, and optimizers (CMA-ES, differential evolution) become
#: hopeless in much more than a few hundred dimensions.
MAX_DISTURBANCE_POINTS = 100


class SpaceError(ScenarioError):
    """An invalid perturbation spec (field, value, rule, like a scenario error)."""


@dataclass(frozen=True)
class Dimension:
    """One coordinate of a space.

    Attributes
    ----------
    name : str
        Column name in ``runs.csv`` (``dx_0``, ``dtheta_2``, ``K_f``, ``d1_0_3``).
    kind : str
        ``poses``, ``headings``, ``param`` or ``disturbance``.
    lo, hi : float
        Range of the coordinate, in its unit (m, rad, the parameter's unit, -).
    index : tuple of int
        Where it goes: ``(i, column)`` of ``robots`` for poses/headings,
        ``(i, channel, m)`` of ``disturbance.points``; ``()`` for parameters.
    """

    name: str
    kind: str
    lo: float
    hi: float
    index: tuple = ()


@dataclass(frozen=True)
class Space:
    """A perturbation space around a base scenario.

    Attributes
    ----------
    specs : tuple of str
        The specs it was parsed from (recorded in a campaign's spec).
    seed : bool
        Whether each run draws its own disturbance seed.
    dims : tuple of Dimension
    disturbance_points : int
        ``K`` of ``disturbance=K`` (0 without).
    """

    specs: tuple
    seed: bool
    dims: tuple
    disturbance_points: int = 0

    @property
    def dimension(self):
        """Number of coordinates of a point."""
        return len(self.dims)

    @property
    def names(self):
        """Coordinate names, in order (the ``runs.csv`` columns)."""
        return [d.name for d in self.dims]

    @property
    def bounds(self):
        """``ndarray (dimension, 2)``: ``[lo, hi]`` of every coordinate."""
        return np.array([[d.lo, d.hi] for d in self.dims], dtype=float).reshape(-1, 2)

    def from_unit(self, u):
        """Map a point of the unit cube ``[0, 1]^dimension`` onto the space."""
        b = self.bounds
        return b[:, 0] + np.asarray(u, float) * (b[:, 1] - b[:, 0])

    def to_unit(self, point):
        """Inverse of :meth:`from_unit` (coordinates of zero width map to 0)."""
        b = self.bounds
        width = b[:, 1] - b[:, 0]
        return np.divide(np.asarray(point, float) - b[:, 0], width, out=np.zeros(len(b)), where=width > 0)

    def sample(self, rng):
        """A point drawn uniformly from the space.

        Parameters
        ----------
        rng : numpy.random.Generator

        Returns
        -------
        ndarray, shape (dimension,)
        """
        return self.from_unit(rng.random(self.dimension))

    def overrides(self, base, point):
        """The scenario overrides (``formation_model.scenario.with_overrides``) of a point."""
        point = np.asarray(point, float)
        if point.shape != (self.dimension,):
            raise SpaceError("point", point.tolist(), f"must have {self.dimension} coordinates")
        out = {}
        robots = None
        points = None
        for d, value in zip(self.dims, point):
            if d.kind == "param":
                out[d.name] = float(value)
            elif d.kind in ("poses", "headings"):
                robots = np.array(base.robots, float) if robots is None else robots
                robots[d.index] += value
            else:
                if points is None:
                    points = np.zeros((base.n_followers, 2, self.disturbance_points))
                points[d.index] = value
        if robots is not None:
            out["robots"] = robots.tolist()
        if points is not None:
            out["disturbance.points"] = points.tolist()
        return out

    def apply(self, base, point, seed=None):
        """The validated scenario of a point.

        Parameters
        ----------
        base : formation_model.Scenario
        point : array_like, shape (dimension,)
        seed : int, optional
            Disturbance seed of the run (used when :attr:`seed` is set).

        Returns
        -------
        formation_model.Scenario

        Raises
        ------
        formation_model.ScenarioError
            When the perturbed scenario is invalid (e.g. two robots moved onto
            each other).
        """
        over = self.overrides(base, point)
        if self.seed and seed is not None:
            over["seed"] = int(seed)
        return scenario_mod.with_overrides(base, over)


def parse_range(name, text, sep=":", count=2):
    """Split ``LO:HI`` (or ``START:STOP:COUNT``) into floats.

    Raises
    ------
    SpaceError
        When a part is missing or not a finite number.
    """
    parts = text.split(sep)
    if len(parts) != count:
        form = "LO:HI" if count == 2 else "START:STOP:COUNT"
        raise SpaceError(name, text, f"must be {form}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise SpaceError(name, text, "parts must be numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise SpaceError(name, text, "parts must be finite")
    return values


def _positive(name, text):
    try:
        value = float(text)
    except ValueError:
        raise SpaceError(name, text, "must be a number") from None
    if not (math.isfinite(value) and value > 0):
        raise SpaceError(name, text, "must be a finite number > 0")
    return value


#: Parameters a campaign may not vary: every run of a batch shares one time
#: grid (``hybrid.simulate_batch``), fixed by the sampling time ``t_s`` and the
#: duration. Vary them with one campaign per value (``--set t_s=...``).
FIXED_GRID = ("t_s", "duration")
#: The rule of a refused :data:`FIXED_GRID` name.
FIXED_GRID_RULE = ("cannot be perturbed or swept: the runs of a campaign share one time grid; run one "
                   "campaign per value with --set NAME=VALUE")


def _check_shift(base, name, text, size, columns):
    """Refuse a ``poses=M`` / ``headings=A`` whose shifted robots overflow.

    A point is drawn as ``lo + u (hi - lo)``: ``2 size`` and every robot's
    coordinate ``+- size`` must be finite numbers, else the perturbed runs
    would be refused one by one as ``robots`` (``poses=1e308``).
    """
    robots = np.array(base.robots, float)[:, list(columns)]
    with np.errstate(over="ignore", invalid="ignore"):
        ends = np.concatenate([robots - size, robots + size, [2.0 * size]], axis=None)
    if not np.all(np.isfinite(ends)):
        raise SpaceError(name, text, "too large: the shifted robots' coordinates overflow")


def check_parameter_value(base, name, value):
    """Validate one parameter value against the scenario's domain.

    Raises
    ------
    SpaceError
        Naming the parameter, the value and the scenario rule it breaks.
    """
    try:
        scenario_mod.with_overrides(base, {name: float(value)})
    except ScenarioError as exc:
        raise SpaceError(name, value, f"outside the parameter's domain: {exc}") from None


def parse_space(specs, base, *, allow_disturbance=False):
    """Parse perturbation specs into a :class:`Space` around ``base``.

    Parameters
    ----------
    specs : sequence of str
        See the module table; an empty sequence means ``["seed"]``.
    base : formation_model.Scenario
        The scenario being perturbed (its followers, parameter domains).
    allow_disturbance : bool
        Accept ``disturbance=K`` (falsification).

    Returns
    -------
    Space

    Raises
    ------
    SpaceError
        Unknown name, malformed value, repeated spec, empty range, a range
        end outside the parameter's domain (field, value and rule named).
    """
    specs = tuple(specs) or (SEED_SPEC,)
    seed = False
    dims = []
    seen = set()
    n = base.n_followers
    K = 0
    for text in specs:
        name, sep, value = str(text).partition("=")
        name = name.strip()
        value = value.strip()
        if name in seen:
            raise SpaceError(name, text, "given twice")
        seen.add(name)
        if name == SEED_SPEC and not sep:
            seed = True
        elif name == "poses" and sep:
            m = _positive(name, value)
            _check_shift(base, name, value, m, (0, 1))
            dims += [Dimension(f"dx_{i}", "poses", -m, m, (i, 0)) for i in range(n)]
            dims += [Dimension(f"dy_{i}", "poses", -m, m, (i, 1)) for i in range(n)]
        elif name == "headings" and sep:
            a = _positive(name, value)
            _check_shift(base, name, value, a, (2,))
            dims += [Dimension(f"dtheta_{i}", "headings", -a, a, (i, 2)) for i in range(n)]
        elif name == "disturbance" and sep:
            if not allow_disturbance:
                raise SpaceError(name, text, "disturbance=K is a falsification search space "
                                 "(formation falsify --over); ensembles vary the disturbance with 'seed'")
            if not value.isdigit() or not 1 <= int(value) <= MAX_DISTURBANCE_POINTS:
                raise SpaceError(name, value, f"must be an integer K, 1 <= K <= {MAX_DISTURBANCE_POINTS}")
            K = int(value)
            lo, hi = points_range(base.params["chi"], base.params["d_min"], base.params["d_max"])
            if lo > hi:
                raise SpaceError(name, value, f"no control point keeps d in [d_min, d_max]: "
                                 f"2|chi| = {2 * abs(base.params['chi']):g} > d_max - d_min (eq. 1)")
            dims += [Dimension(f"d{c + 1}_{i}_{m}", "disturbance", lo, hi, (i, c, m))
                     for i in range(n) for c in range(2) for m in range(K)]
        elif name in FIXED_GRID and sep:
            raise SpaceError(name, value, FIXED_GRID_RULE)
        elif name in SCALAR_PARAMS + FOLLOWER_PARAMS and sep:
            lo, hi = parse_range(name, value)
            if not lo <= hi:
                raise SpaceError(name, value, "must satisfy LO <= HI")
            for end in (lo, hi):
                check_parameter_value(base, name, end)
            dims.append(Dimension(name, "param", lo, hi))
        else:
            known = ("seed, poses=M, headings=A, NAME=LO:HI with NAME one of "
                     + ", ".join(SCALAR_PARAMS + FOLLOWER_PARAMS))
            if allow_disturbance:
                known += ", disturbance=K"
            raise SpaceError(name or "perturbation", text, f"unknown perturbation; known: {known}")
    _check_corners(base, [d for d in dims if d.kind == "param"])
    return Space(specs, seed, tuple(dims), K)


#: Most parameter ranges whose corners are validated together (2**10 scenarios,
#: a fraction of a second); beyond, each point is still validated when applied.
MAX_CORNER_CHECK = 10


def _check_corners(base, params):
    """Validate every corner of the box of parameter ranges.

    Each end was checked alone; joint rules (``lambda_i < Lambda_i``) can
    still fail at a corner, and a run should not find that out mid-campaign.
    """
    if not 2 <= len(params) <= MAX_CORNER_CHECK:
        return
    for corner in np.ndindex(*(2,) * len(params)):
        over = {d.name: (d.lo, d.hi)[c] for d, c in zip(params, corner)}
        try:
            scenario_mod.with_overrides(base, over)
        except ScenarioError as exc:
            raise SpaceError(", ".join(over), list(over.values()),
                             f"this corner of the parameter ranges is not a valid scenario: {exc}") from None
