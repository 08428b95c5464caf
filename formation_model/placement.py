"""Where the robots start: random placement in an annulus and the placement rules.

``robots = [[x, y, theta], ...]`` or ``[robots] random = N`` (followers
uniform in an annulus around the origin, redrawn when closer than the
largest ``Lambda``); then coincident starts are refused and starts within
``lambda`` (of another robot, an obstacle, or of an obstacle to the leader's
path) are warned about (:attr:`formation_model.scenario.Scenario.warnings`).

References
----------
Guerra et al. 2015, section 3 (the sets ``X_lambda_i``, ``X_Lambda_i``).
"""

import math

import numpy as np

from .scenario_checks import ScenarioError, _array, _number, _require, _unknown_keys

__all__ = ["parse_robots", "check_placement", "COINCIDENT_FRACTION", "LEADER_PATH_SAMPLES_PER_LAMBDA",
           "LEADER_PATH_MAX_SAMPLES"]

#: Two robots (or a robot and an obstacle) closer than this fraction of the
#: safety radius ``lambda`` are one point for the model: the avoidance gain
#: ``rho_ca = v_max (1 + d_max)/d_c`` of eq. 19 is then above 1000 times its
#: value at ``lambda``, and the bearing between them is not physically
#: defined. Such placements are refused; closer than ``lambda`` they are only
#: warned about (:attr:`Scenario.warnings`).
COINCIDENT_FRACTION = 1e-3


def parse_robots(value, params):
    """The followers' start poses ``(n, 3)`` [m, m, rad] of a ``robots`` entry:
    rows as given, or a ``{random, r_min, r_max, placement_seed}`` table drawn
    by :func:`_random_placement`."""
    if isinstance(value, dict):
        _unknown_keys("robots.", value, ("random", "r_min", "r_max", "placement_seed"))
        count = value.get("random")
        _require(isinstance(count, int) and not isinstance(count, bool) and count >= 1, "robots.random",
                 count, "must be an integer >= 1 (number of followers)")
        r_min = _number("robots.r_min", value.get("r_min", 1.5))
        r_max = _number("robots.r_max", value.get("r_max", 3.0))
        _require(0 < r_min < r_max, "robots.r_max", r_max, f"must satisfy 0 < r_min ({r_min}) < r_max")
        seed = value.get("placement_seed", 0)
        _require(isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0, "robots.placement_seed", seed,
                 "must be an integer >= 0")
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


def check_placement(leader, robots, obstacles, lam, duration):
    """Refuse coincident starts; return warnings for starts within ``lambda``.

    Robots (leader included) and obstacles closer than
    :data:`COINCIDENT_FRACTION` times the safety radius of the pair (the
    follower's ``lambda_i``, the smaller one for two followers, the smallest
    for the leader and an obstacle) are refused; closer than that radius they
    start inside the avoidance zone and are reported. Two obstacles at one
    place are harmless and not checked.

    Returns
    -------
    list of str
        One line per placement within ``lambda``, and per obstacle within
        ``min(lambda)`` of the leader's path (the leader does not avoid).
    """
    pts = np.vstack(([leader.start[:2]], robots[:, :2], obstacles))
    names = ["leader"] + [f"robots[{i}]" for i in range(len(robots))] + \
        [f"obstacles[{j}]" for j in range(len(obstacles))]
    lam = np.asarray(lam, dtype=float)
    # safety radius of each point: the follower's own; min(lambda) for the leader and obstacles
    own = np.concatenate(([lam.min()], lam, np.full(len(obstacles), np.inf)))
    radius = np.minimum(own[:, None], own[None, :])
    n_r = 1 + len(robots)
    radius[n_r:, n_r:] = np.nan          # obstacle pairs: not checked
    radius[0, n_r:] = radius[n_r:, 0] = lam.min()
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    warnings = []
    for a, b in zip(*np.triu_indices(len(pts), 1)):
        r = radius[a, b]
        if np.isnan(r):
            continue
        _require(d[a, b] > COINCIDENT_FRACTION * r, names[b], pts[b].tolist(),
                 f"starts on top of {names[a]}: {d[a, b]:.3g} m apart, less than {COINCIDENT_FRACTION:g} "
                 f"lambda = {COINCIDENT_FRACTION * r:.3g} m (positions must differ)")
        if d[a, b] < r:
            warnings.append(f"{names[b]} starts {d[a, b]:.3g} m from {names[a]}, within lambda = {r:g} m "
                            "(the run starts in avoidance)")
    warnings += _leader_path_warnings(leader, obstacles, lam.min(), duration)
    return warnings


#: The leader's path is sampled every ``lambda / LEADER_PATH_SAMPLES_PER_LAMBDA``
#: metres for the obstacle warning, then the closest approach is refined
#: between the neighbouring samples (``scipy.optimize.minimize_scalar``).
LEADER_PATH_SAMPLES_PER_LAMBDA = 20
#: At most this many samples (long paths are sampled more coarsely).
LEADER_PATH_MAX_SAMPLES = 100_000


def _leader_path_warnings(leader, obstacles, lam_min, duration):
    """Obstacles within ``lam_min`` of the leader's path over ``[0, duration]``."""
    if len(obstacles) == 0:
        return []
    horizon = min(duration, leader.duration)
    n = int(min(LEADER_PATH_MAX_SAMPLES,
                math.ceil(horizon * leader.v_max * LEADER_PATH_SAMPLES_PER_LAMBDA / lam_min) + 2))
    t = np.linspace(0.0, horizon, n)
    xy = leader.states(t)[:, :2]
    out = []
    for j, ob in enumerate(obstacles):
        dist = np.hypot(*(xy - ob).T)
        m = int(np.argmin(dist))
        # refine the closest approach between the neighbouring samples
        lo, hi = t[max(m - 1, 0)], t[min(m + 1, n - 1)]
        from scipy.optimize import minimize_scalar   # loaded on first use (start-up time)

        best = minimize_scalar(lambda s: math.hypot(*(leader.state(s)[:2] - ob)), bounds=(lo, hi),
                               method="bounded", options={"xatol": 1e-9})
        t_c, d_c = (best.x, best.fun) if best.fun < dist[m] else (t[m], dist[m])
        if d_c < lam_min:
            out.append(f"obstacles[{j}] lies {d_c:.3g} m from the leader's path at t = {t_c:.4g} s, "
                       f"within lambda = {lam_min:g} m (the leader does not avoid obstacles)")
    return out
