"""A continuous-time run that crawled (issues 11, 12): the ``paper`` scenario
with perturbed initial poses and another disturbance seed. At t ~ 51.957 s
follower[0] passes within 0.2 mm of its avoidance meeting point, where the
surfaces ``gamma`` and ``gate_ca`` (functions of the bearing of that point)
are ~10^4 times steeper than the state's error control sees; the solver's
interpolant then showed a root of ``gate_ca`` 1.45 us after every restart,
and the engine advanced 1.45 us per event (about 5 million events to the
end). The run must end with a named status: not a speed assertion, a hang
watchdog.
"""

import signal

import numpy as np

import hybrid
from formation_model import scenario
from formation_model.simulation import simulate_scenario

#: Wall time after which the run counts as hung, s: ~10x what it needs on a
#: loaded 2-core machine; the crawl needed hours.
WATCHDOG_S = 120

RUN0 = """\
# scenario 'paper', written by formation_model.scenario.to_toml
name = "paper"
seed = 1722792823
duration = 60.0
semantics = "continuous"
robots = [[-0.4267325695229004, -2.235404727497006, 1.71], [-1.495531482270035, -2.4903923804825436, -2.32],
          [-1.7048793829134612, 1.7613354484061206, -1.32]]
obstacles = [[4.86, 2.28], [8.61, 7.48]]

[params]
d_min = -0.1
d_max = 0.2
v_L_max = 0.5
omega_L_max = 0.2
v_max = 2.0
omega_max = 20.0
K_f = 5.0
rho_f = 0.01
rho_1 = 2.0
rho_rdv = 0.1
K_rdv = 1.0
kappa = 0.5
rho_2 = 0.1
k = 0.25
eta_bar = 0.05
alpha = 2.0
beta = 1.0
chi = 0.1
rand_amp = 0.1
rand_hold = 0.1
t_s = 0.01
delta_min = 0.7
delta_max = 1.3
meeting_band = 0.05
delta = [0.8, 1.0, 1.2]
delta_tilde = [1.0, 1.2, 1.4]
lambda = [0.5, 0.5, 0.5]
Lambda = [0.7, 0.7, 0.7]

[variants]
avoidance_exit = "corrected"
denominator = "literal"
eta_v = "bound"
rendezvous_omega = "eq14"

[leader]
start = [0.0, 0.0, 0.0]
segments = [[10.0, 0.3, 0.0], [15.0, 0.3, 0.1], [10.0, 0.3, 0.0], [15.0, 0.3, -0.1], [10.0, 0.3, 0.0]]

[solver]
rtol = 1e-06
atol = 1e-06
surface_tol = 0.01
"""


class Hung(Exception):
    """The run went past :data:`WATCHDOG_S` of wall time."""


def test_run_through_a_near_singular_meeting_point_ends_with_a_named_status(tmp_path):
    path = tmp_path / "run0.toml"
    path.write_text(RUN0)
    sc = scenario.load(path)

    def fire(signum, frame):
        raise Hung(f"still running after {WATCHDOG_S} s of wall time (a crawl)")
    previous = signal.signal(signal.SIGALRM, fire)
    signal.alarm(WATCHDOG_S)
    try:
        tr = simulate_scenario(sc)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert tr.status in hybrid.STATUSES
    # every status message says where the run ended ("reached t=60.0", "up to t=...")
    assert "t=" in tr.message
    assert np.all(np.isfinite(tr.x))
    assert tr.status != "finished" or tr.t[-1] == sc.duration
