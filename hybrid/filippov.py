"""Filippov sliding on discontinuity surfaces.

For a flow affine in the side vector ``sigma`` the Filippov convex
combination on a set ``S`` of surfaces equals Utkin's equivalent control:
the ``sigma_S`` that solves ``ds_S/dt = 0``. The engine obtains the affine
decomposition ``f(sigma) = f_0 + sum_k sigma_k f_k`` from flow evaluations at
interior points (``sigma_k = 0`` and ``0.5``: the flow may switch terms on only
strictly inside the sliding region, like the paper's "``v_i`` if
``eps_f = 0``") and ``ds/dt`` from central differences of ``s`` along those
vectors, then solves the small linear system.

The differences are of order 4 (the five-point stencil, ``(8 (s(h) - s(-h))
- (s(2h) - s(-2h))) / 12 h``). An error ``e`` of the rate along the sliding
field makes ``s`` drift by ``e`` per second while "sliding", and near U3's
singularity the surfaces curve on a scale of microns: with the order-2
difference ``(s(h) - s(-h)) / 2h`` the sliding motions on ``gate_ca`` of the
continuous evidence drifted off their surface by up to 5e-4 (run 0 at
19.72 s: a rate error of 0.012 out of 640), which rule 6 of
:mod:`hybrid.verify` rejects (``tests/hybrid/test_sliding_stays_on_surface.py``:
a surface ``y = A sin(W x)`` slid on, closed form).

The probes keep clear of kinks. A surface function with a kink within the
probe (where a location's ``kinks`` change sign: a participant's weight
reaching its clip as the gate of U3 reaches zero, say) gives a central
difference that mixes the rates on both sides of the kink, by amounts that
differ between the probe directions; the flow then looks non-affine in
``sigma``, the sides' rates and the equivalent value disagree, and the
sliding decision failed again and again (``tests/hybrid/test_filippov_probe.py``).
So the step shrinks until no kink of the probed agents' locations changes
sign between the outer probe points and the state, down to `MIN_PROBE_STEP`.

References
----------
P. T. Piiroinen and Yu. A. Kuznetsov, "An event-driven method to simulate
Filippov systems with accurate computing of sliding motions", ACM TOMS 34(3),
2008.
"""

import numpy as np

from .automaton import pick

__all__ = ["surface_rates", "side_rates", "equivalent_sigma", "probe_plan", "PROBE_STEP", "MIN_PROBE_STEP",
           "SINGULAR_RTOL"]

#: Relative step of the central differences of ``s`` (scaled by the state and
#: the direction). Round-off bounds a rate's relative error by about ``eps /
#: PROBE_STEP = 2e-10``; truncation by ``PROBE_STEP^4`` times the surface's
#: fifth derivative (module docstring).
PROBE_STEP = 1e-6
#: Smallest relative step the probe shrinks to near a kink (module
#: docstring): round-off then bounds a rate's relative error by about
#: ``eps / MIN_PROBE_STEP = 2e-6``, which only the evaluations within that
#: distance of a kink see.
MIN_PROBE_STEP = 1e-10
#: ``ds_S/dt`` independent of ``sigma_S`` when ``B`` is this close to
#: singular (relative): no equivalent control, hence no sliding.
SINGULAR_RTOL = 1e-12


def probe_plan(system, modes, keys):
    """What the rates of several surfaces evaluate: each distinct surface
    function once, and where each key reads its value.

    Parameters
    ----------
    keys : list of (agent, slot)

    Returns
    -------
    fns : list of callable
        The distinct surface functions ``s(t, x, p)`` of the keys (the copies
        of a family share one, evaluated vectorized); when there are several
        and the system has a ``surfaces`` callback, that callback alone
        (every agent's values, one call).
    picks : list of (int, int)
        Per key, the index of its function in ``fns`` and the index of the
        key's value in what it returns (the copy, or the flat index of
        ``(agent, slot)`` in the surfaces callback's matrix).
    kinks : list of callable
        The distinct ``kinks(t, x, p)`` of the keys' locations, which the
        probes keep clear of (module docstring).
    """
    fns, where, picks, kinks = [], {}, [], []
    for a, j in keys:
        ag = system.agents[a]
        loc = ag.automaton.locations[modes[a]]
        if loc.kinks is not None and all(k is not loc.kinks for k in kinks):
            kinks.append(loc.kinks)
        fn = loc.surfaces[j]
        n = where.get(id(fn))
        if n is None:
            n = where[id(fn)] = len(fns)
            fns.append(fn)
        picks.append((n, ag.copy))
    if len(fns) > 1 and system.surfaces is not None:
        # several surface functions (agents in different locations): the
        # system's surfaces callback gives every agent's values in one call
        # (System(surfaces=...): the same values), one evaluation per probe
        # point instead of one per function
        shape = system.occupancy(modes).used.shape
        frozen = np.array(modes, copy=True)

        def every_surface(t, x, p):
            return system.checked_surfaces(t, x, p, frozen, shape)
        return [every_surface], [(0, a * shape[1] + j) for a, j in keys], kinks
    return fns, picks, kinks


def _state_scale(x):
    """``max(1, max|x|)``: the scale of the probe step."""
    return max(1.0, float(np.abs(x).max()))


def _kink_values(kinks, p, t, x):
    return np.concatenate([np.ravel(k(t, x, p)) for k in kinks])


def _clear_step(kinks, p, t, x, v, h, h_min, with_time, here):
    """The largest of ``h, h/16, ...`` (at least ``h_min``) over which no kink
    changes sign between ``x - 2h v``, ``x`` and ``x + 2h v`` (the stencil's
    outer points); ``here``, the signs of the kinks at ``(t, x)``."""
    while h > h_min:
        dt = 2.0 * h if with_time else 0.0
        if (np.all(np.sign(_kink_values(kinks, p, t + dt, x + 2.0 * h * v)) == here)
                and np.all(np.sign(_kink_values(kinks, p, t - dt, x - 2.0 * h * v)) == here)):
            return h
        h = max(h / 16.0, h_min)
    return h


def _rates(plan, p, t, x, v, x_scale, with_time, out, kink_signs=None):
    """Central differences (order 4) of the planned surfaces along ``v`` into
    ``out`` (see `surface_rates`), over a step clear of the plan's kinks
    (``kink_signs``: their signs at ``(t, x)``, when the caller probes
    several directions at one state)."""
    fns, picks, kinks = plan
    scale = x_scale / max(1.0, float(np.abs(v).max()))
    h = PROBE_STEP * scale
    if kinks:
        if kink_signs is None:
            kink_signs = np.sign(_kink_values(kinks, p, t, x))
        h = _clear_step(kinks, p, t, x, v, h, MIN_PROBE_STEP * scale, with_time, kink_signs)
    dt = h if with_time else 0.0
    # one set of probe points for all surfaces, so that a model caching on
    # the state shares its work between them
    values = [tuple(fn(t + c * dt, x + (c * h) * v, p) for c in (1.0, -1.0, 2.0, -2.0)) for fn in fns]
    twelve_h = 12.0 * h
    for n, (f, k) in enumerate(picks):
        p1, m1, p2, m2 = values[f]
        out[n] = (8.0 * (pick(p1, k) - pick(m1, k)) - (pick(p2, k) - pick(m2, k))) / twelve_h
    return out


def surface_rates(system, p, t, x, modes, keys, v, with_time=True, *, plan=None, x_scale=None):
    """Directional derivatives ``ds/dt`` of several surfaces along ``dx/dt = v``.

    Central differences of order 4 (module docstring) at ``(t +- h, x +- h v)``
    and ``(t +- 2h, x +- 2h v)``, with ``h`` scaled to the state and the
    direction. Each distinct surface function is
    evaluated once per point, so the copies of a family share the cost.

    Parameters
    ----------
    keys : list of (agent, slot)
    v : ndarray, shape (n_state,)
    plan, x_scale : optional
        ``probe_plan(system, modes, keys)`` and ``max(1, max|x|)``, when the
        caller probes several directions at one state (computed once).

    Returns
    -------
    ndarray, shape (len(keys),)
    """
    if plan is None:
        plan = probe_plan(system, modes, keys)
    if x_scale is None:
        x_scale = _state_scale(x)
    return _rates(plan, p, t, x, v, x_scale, with_time, np.empty(len(keys)))


def side_rates(system, p, rhs, t, x, modes, sigma, agent, slot):
    """``ds/dt`` on the ``+1`` and ``-1`` sides of one surface.

    Returns
    -------
    (float, float)
        Rates with ``sigma_slot = +1`` and ``-1`` (other entries as given).
    """
    out = []
    for side in (1.0, -1.0):
        sg = sigma.copy()
        sg[agent, slot] = side
        out.append(surface_rates(system, p, t, x, modes, [(agent, slot)], rhs(t, x, modes, sg))[0])
    return out[0], out[1]


def equivalent_sigma(system, p, rhs, t, x, modes, sigma, sliding, plan=None, bound=False):
    """Equivalent side values on the sliding set and the sliding vector field.

    Parameters
    ----------
    sliding : list of (agent, slot)
        Surfaces currently slid on.
    plan : optional
        ``probe_plan(system, modes, sliding)``, when the caller keeps it
        while the modes and the sliding set stay the same.
    bound : bool
        The vector field from the equivalent values clipped to ``[-1, 1]``:
        Filippov's convex combination of the sides' flows, bounded by them.
        The solver's stages beyond the instant where an equivalent value
        leaves ``[-1, 1]`` (a sliding exit, located afterwards from
        ``sigma_eq`` itself) then see the flow of the side the motion
        leaves on, not an extrapolation that grows without bound where
        ``ds_S/dt`` stops depending on ``sigma_S``.

    Returns
    -------
    sigma_eq : ndarray, shape (len(sliding),)
        Solution of ``ds_S/dt = 0``; the motion is a Filippov sliding motion
        while every entry lies in ``[-1, 1]``.
    f : ndarray
        The sliding vector field ``f_0 + sum_k sigma_eq_k f_k``.
    ok : bool
        False when ``ds_S/dt`` does not depend on ``sigma_S`` (no sliding).
    """
    base = sigma.copy()
    for a, j in sliding:
        base[a, j] = 0.0
    f0 = rhs(t, x, modes, base)
    m = len(sliding)
    cols = []
    for a, j in sliding:
        sg = base.copy()
        sg[a, j] = 0.5
        cols.append((rhs(t, x, modes, sg) - f0) / 0.5)
    if plan is None:
        plan = probe_plan(system, modes, sliding)
    x_scale = _state_scale(x)
    # column k of B: the rates along f_k, probed at time t, before those
    # along f_0 at t +- h: callbacks that remember values per instant still
    # hold t's from the flow evaluations above
    bmat = np.empty((m, m))
    signs = np.sign(_kink_values(plan[2], p, t, x)) if plan[2] else None
    for k in range(m):
        _rates(plan, p, t, x, cols[k], x_scale, False, bmat[:, k], signs)
    avec = _rates(plan, p, t, x, f0, x_scale, True, np.empty(m), signs)
    scale = max(1.0, float(np.abs(avec).max()))
    if m == 1:
        if abs(bmat[0, 0]) <= SINGULAR_RTOL * scale:
            return np.zeros(1), f0, False
        seq = -avec / bmat[0, 0]
    else:
        # Hadamard ratio |det B| / prod(row norms) measures how far B is from
        # singular at the cost of one LU factorisation (no SVD)
        norms = np.prod(np.linalg.norm(bmat, axis=1))
        if norms == 0.0 or abs(np.linalg.det(bmat)) <= SINGULAR_RTOL * norms:
            return np.zeros(m), f0, False
        seq = np.linalg.solve(bmat, -avec)
    weights = np.clip(seq, -1.0, 1.0) if bound else seq
    f = f0 + sum(weights[k] * cols[k] for k in range(m))
    return seq, f, True
