"""The built-in ``paper`` scenario: section 4 of the paper, completed.

Values printed in section 4 (kept as printed):

- ``N = 4`` robots: the leader and 3 followers; ``t_s = 0.01`` s;
- ``v_L_max = 0.5`` m/s, ``v_max = 2`` m/s;
- ``K_f = 5``, ``rho_f = 0.01`` (following); ``rho_1 = 2``, ``rho_rdv = 0.1``
  (rendezvous); ``rho_2 = 0.1`` (avoidance);
- ``0.7 < delta_i < 0.9 + 0.1 N = 1.3`` (so ``delta_min = 0.7``,
  ``delta_max = 1.3``);
- ``d_i = chi sin(t) + 0.1 rand`` with ``|chi| <= 0.5`` (``rand_amp = 0.1``);
- followers placed at random with random headings; obstacles on the
  leader's path; the leader follows a predefined path.

Values the paper leaves open, chosen here:

- ``chi = 0.1``: a tenth of a disturbance, small enough for the paper's
  "sufficiently small ``d_min, d_max``" (section 3.4). The disturbance then
  ranges over ``[-0.1, 0.2]``, and ``d_min = -0.1``, ``d_max = 0.2`` are
  chosen tight on that range.
- ``rand_hold = 0.1`` s: the random part is redrawn ten times a second,
  faster than the robots' time constants (about 1 s) yet without turning the
  continuous-time run into one discontinuity per ``t_s``.
- ``delta = (0.8, 1.0, 1.2)`` m: spread inside ``(0.7, 1.3)``;
  ``delta_tilde = delta + 0.2`` m (the ramp of ``zeta`` ends well before
  ``Delta_i = delta_i + v_L_max T_f_bar``, about ``delta_i + 0.74`` m);
  ``Delta`` is left to that formula.
- ``lambda = 0.5`` m and ``Lambda = 0.7`` m: the paper ties ``delta_min =
  0.7`` to "the collision avoidance minimum distance", so ``Lambda_i =
  delta_min`` and ``lambda_i`` below it with a 0.2 m hysteresis.
- ``K_rdv = 1`` 1/s, ``kappa = 0.5`` (``v_i`` on while ``|eps_rdv| <=
  pi/4``).
- ``k = 0.25``: section 3.4 needs ``cos(k pi) > (M - 2)/(M - 1)``, which for
  up to ``M = 4`` participants means ``k < 0.27``; its request of ``k`` close
  to 1 contradicts this (docs/design.md §9), and the condition that is
  actually used in the argument wins.
- ``eta_bar = 0.05`` (m/s, rad/s): bound on the differentiator error after
  its transient.
- ``alpha = 2``, ``beta = 1``: differentiator gains; with them the estimate
  of a leader moving at constant velocity is within ``1e-4`` m/s of it
  after 4 s (tests/formation_model/test_components.py).
- ``omega_L_max = 0.2`` rad/s (the path turns at 0.1 rad/s) and
  ``omega_max = 20`` rad/s (above the largest U1 turn rate of the
  paper values, about 15 rad/s; it saturates only the unbounded gains: eq. 16's
  ``z_1i/([d_max - d_min]|v_i|)`` and eq. 19's ``rho_ca`` as ``d_ci -> 0``).
- ``meeting_band = 0.05`` m: a robot's weight in the meeting point of
  section 3.4 fades from 1 to 0 over the last 5 cm before the participation
  radius, so that ``(x_c, y_c)`` is continuous in the positions (the plain
  mean, ``meeting_band = 0``, jumps when a robot crosses the radius, which
  continuous-time event location cannot integrate past).
- Leader path: from ``(0, 0)`` heading east at 0.3 m/s, 10 s straight, a
  left arc at 0.1 rad/s for 15 s, 10 s straight, a right arc at -0.1 rad/s
  for 15 s, 10 s straight (60 s in all; ``v_L = 0.3 <= v_L_max``).
- Obstacles: two, 1 m to the left of the leader's position at ``t = 22`` s
  and 1 m to its right at ``t = 47`` s, i.e. on the band the formation
  sweeps (the leader itself passes at 1 m, outside ``Lambda``).
- Followers: drawn once from ``numpy.random.default_rng(2015)``, distance to
  the leader uniform in ``[1.5, 3]`` m, bearing and heading uniform in
  ``[-pi, pi)``, at least 1 m apart, rounded to 0.01; written out below so
  that ``--seed`` changes the disturbances only.
- ``seed = 0`` (disturbances), ``duration = 60`` s.
- Variants: ``denominator = literal`` and ``rendezvous_omega = eq14`` (as
  printed; eq. 14 is the law the rendezvous lemma is derived from, eq. 16's
  gain is unbounded at ``v_i = 0``), ``eta_v = bound`` (the robust reading of
  an unknown error, as eq. 14 treats ``S_alpha``), ``avoidance_exit =
  corrected`` (two statements of the text against one of eq. 8, and the
  literal one leaves no hysteresis).
- Solver: continuous ``rtol = 1e-6``, ``atol = 1e-6``; sampled
  ``surface_tol = 0.01`` (the tolerance that replaces "``eps_f = 0``").

Known consequences: the printed ``rho_rdv = 0.1`` and ``rho_1 = 2`` violate
``rho_rdv > (v_L_hat + eta_bar)/cos^2(kappa pi/2) + rho_1``, and ``rho_2 =
0.1``, ``v_max = 2`` violate ``lambda_i > t_ca v_max``; ``formation check
paper`` reports them.

References
----------
Guerra et al. 2015, section 4.
"""

__all__ = ["paper_scenario"]


def paper_scenario():
    """Raw scenario dict of the ``paper`` scenario (same schema as a TOML file).

    Returns
    -------
    dict
        A fresh dict; see the module docstring for every value.
    """
    return {
        "name": "paper",
        "seed": 0,
        "duration": 60.0,
        "semantics": "continuous",
        "params": {
            "d_min": -0.1, "d_max": 0.2,
            "v_L_max": 0.5, "omega_L_max": 0.2, "v_max": 2.0, "omega_max": 20.0,
            "K_f": 5.0, "rho_f": 0.01,
            "rho_1": 2.0, "rho_rdv": 0.1, "K_rdv": 1.0, "kappa": 0.5,
            "rho_2": 0.1, "k": 0.25,
            "delta": [0.8, 1.0, 1.2], "delta_tilde": [1.0, 1.2, 1.4],
            "lambda": [0.5, 0.5, 0.5], "Lambda": [0.7, 0.7, 0.7],
            "delta_min": 0.7, "delta_max": 1.3,
            "eta_bar": 0.05, "alpha": 2.0, "beta": 1.0,
            "chi": 0.1, "rand_amp": 0.1, "rand_hold": 0.1,
            "t_s": 0.01, "meeting_band": 0.05,
        },
        "variants": {"denominator": "literal", "rendezvous_omega": "eq14", "eta_v": "bound",
                     "avoidance_exit": "corrected"},
        "leader": {"start": [0.0, 0.0, 0.0],
                   "segments": [[10.0, 0.3, 0.0], [15.0, 0.3, 0.1], [10.0, 0.3, 0.0],
                                [15.0, 0.3, -0.1], [10.0, 0.3, 0.0]]},
        "robots": [[-0.39, -2.22, 1.71], [-1.54, -2.52, -2.32], [-1.63, 1.85, -1.32]],
        "obstacles": [[4.86, 2.28], [8.61, 7.48]],
        "solver": {"rtol": 1e-6, "atol": 1e-6, "surface_tol": 0.01},
    }
