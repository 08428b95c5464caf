"""The supervisor of eq. 7-8 as a ``hybrid`` automaton family.

One automaton ``follower`` with ``copies = n_followers`` and the locations
``following`` (U1, ``p_i = 1``), ``rendezvous`` (U2, ``p_i = 2``) and
``avoidance`` (U3, ``p_i = 3``). With ``clearance_i`` the distance to the
nearest other robot or obstacle (so ``q in X_r_i`` iff ``clearance_i <= r``)
the edges are the switching instants of eq. 8:

=========================  ==================================================  ========
edge                       guard                                               priority
=========================  ==================================================  ========
following -> avoidance     ``clearance <= lambda_i``                            2
rendezvous -> avoidance    ``clearance <= lambda_i``                            2
following -> rendezvous    ``clearance >= lambda_i`` and ``z_1i >= Delta_i``      1
rendezvous -> following    ``clearance >= lambda_i`` and ``z_1i <= delta_i``      1
avoidance -> following     ``clearance >= r_exit_i`` and ``z_1i <= delta_i``      1
avoidance -> rendezvous    ``clearance >= r_exit_i`` and ``z_1i >= delta_i``      0
=========================  ==================================================  ========

``delta_i < Delta_i`` is the hysteresis between U1 and U2; ``lambda_i <
Lambda_i`` the one of U3 when ``r_exit_i = Lambda_i`` (``avoidance_exit =
corrected``, section 3 text) and none when ``r_exit_i = lambda_i`` (``literal``,
eq. 8 as printed). The paper's strict inequalities (``q notin X``) become
non-strict here; they differ only on the threshold itself, where priorities
decide (avoidance first, as ``q in X_lambda`` overrides the other cases of
eq. 8).

Initial mode (eq. 7): computed by :func:`initial_modes` and passed to
``hybrid.simulate`` as ``mode0``, rather than left to the urgent edges from a
default location, so that no spurious switching event is recorded at
``t = 0`` and the rule is testable on its own.

The discontinuity surfaces of each location are the ``sign()`` terms and the
on/off gates of its control law (see :mod:`formation_model.following`,
:mod:`formation_model.rendezvous`, :mod:`formation_model.avoidance`).

References
----------
Guerra et al. 2015, section 3 (sets ``X_delta``, ``X_Delta``, ``X_lambda``,
``X_Lambda``), eq. (7), (8).
"""

import hybrid
import numpy as np

from .model import AVOIDANCE, FOLLOWING, LOCATIONS, RENDEZVOUS

__all__ = ["build_automaton", "build_system", "initial_modes"]


def build_automaton(model):
    """The supervisor family for one model.

    Parameters
    ----------
    model : FormationModel

    Returns
    -------
    hybrid.Automaton
        Named ``follower``, ``copies = model.n``; locations in the order of
        :data:`formation_model.model.LOCATIONS`.
    """
    z1, clear = model.z1, model.clearance
    lam, r_exit, delta, Delta = (model.level(k) for k in ("lam", "r_exit", "delta", "Delta"))
    in_lambda = hybrid.below(clear, lam, name="clearance")
    out_lambda = hybrid.above(clear, lam, name="clearance")
    out_exit = hybrid.above(clear, r_exit, name="clearance")
    in_delta = hybrid.below(z1, delta, name="z1")
    out_delta = hybrid.above(z1, delta, name="z1")
    out_Delta = hybrid.above(z1, Delta, name="z1")
    rdv_surfaces = [model.s_gate_rdv] + ([model.s_eps_rdv] if model.rdv_sign else [])
    rdv_names = ["gate_rdv"] + (["eps_rdv"] if model.rdv_sign else [])
    locations = [
        hybrid.Location("following", surfaces=[model.s_eps_f, model.s_C_alpha],
                        surface_names=["eps_f", "C_alpha"]),
        hybrid.Location("rendezvous", surfaces=rdv_surfaces, surface_names=rdv_names),
        hybrid.Location("avoidance", surfaces=[model.s_gamma, model.s_gate_ca],
                        surface_names=["gamma", "gate_ca"], kinks=model.k_avoidance,
                        time_scale=model.t_avoidance),
    ]
    edges = [
        hybrid.Edge("following", "avoidance", in_lambda, priority=2),
        hybrid.Edge("rendezvous", "avoidance", in_lambda, priority=2),
        hybrid.Edge("following", "rendezvous", out_lambda & out_Delta, priority=1),
        hybrid.Edge("rendezvous", "following", out_lambda & in_delta, priority=1),
        hybrid.Edge("avoidance", "following", out_exit & in_delta, priority=1),
        hybrid.Edge("avoidance", "rendezvous", out_exit & out_delta, priority=0),
    ]
    return hybrid.Automaton("follower", locations, edges, copies=model.n)


def build_system(model):
    """``hybrid.System`` of the supervisor family with the model's callbacks.

    A batch model (built from a list of records) gives a system with batched
    callbacks (``hybrid.System(..., batched=True)``, sampled semantics), a
    single record the per-run callbacks of both semantics.
    """
    extra = {"batched": True} if model.batched else {}
    return hybrid.System([build_automaton(model)], control=model.control, plant=model.plant, breaks=model.breaks,
                         plant_step=model.plant_step, surfaces=model.all_surfaces, **extra)


def initial_modes(model, x0, t0=0.0):
    """Initial locations by eq. 7.

    Parameters
    ----------
    model : FormationModel
    x0 : ndarray, shape (9 n,) or (B, 9 n)
    t0 : float

    Returns
    -------
    list of str, or list of B such lists for a batch
        Per follower: ``avoidance`` if ``q in X_lambda_i``, else
        ``following`` if ``q_i in X_delta_i``, else ``rendezvous``.
    """
    clear = model.clearance(t0, x0, model.p)
    z1 = model.z1(t0, x0, model.p)
    idx = np.where(clear <= model.lam, AVOIDANCE, np.where(z1 <= model.delta, FOLLOWING, RENDEZVOUS))
    if idx.ndim == 2:
        return [[LOCATIONS[i] for i in row] for row in idx]
    return [LOCATIONS[i] for i in idx]
