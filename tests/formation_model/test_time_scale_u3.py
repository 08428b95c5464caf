"""U3's declared time scale (``hybrid.Location(time_scale=...)``, contract rule 8).

Closed form: one follower with one obstacle well inside the participation
radius (weight 1) and the leader far away, so the meeting point is the
midpoint of the two (section 3.4: the mean of the follower and the
participants) and ``d_c = |p_o - p_i| / 2``. Their offset ``d`` changes at
most at ``2 v_max (1 + d_max)`` (both robots at the speed bound of eq. 1),
so the midpoint's bearing turns at most at ``2 v_max (1 + d_max) / d`` and
``d_c`` changes at most at half that speed: the scale is ``d / (2 v_max (1 +
d_max))`` (``formation_model.avoidance.time_scale``).
"""

import numpy as np
import pytest

from formation_model import FormationModel, scenario
from formation_model.supervisor import build_automaton

FOLLOWER = (-5.0, 0.0, 0.3)
OBSTACLE = (-4.7, 0.4)          # 0.5 m from the follower: inside r_exit - meeting_band


def _model(**params):
    sc = scenario.from_dict({"base": "paper", "robots": [list(FOLLOWER)], "obstacles": [list(OBSTACLE)],
                             "params": {"delta": [1.0], "delta_tilde": [1.2], "lambda": [0.5], "Lambda": [0.7],
                                        **params}})
    return FormationModel(sc.record())


@pytest.mark.parametrize("v_max, d_max", [(2.0, 0.2), (1.0, 0.3)])
def test_the_scale_is_the_meeting_time_of_the_midpoint(v_max, d_max):
    model = _model(v_max=v_max, d_max=d_max)
    x0 = model.initial_state()
    d = np.hypot(OBSTACLE[0] - FOLLOWER[0], OBSTACLE[1] - FOLLOWER[1])
    tau = model.t_avoidance(0.0, x0, None)
    assert tau.shape == (1,)
    assert tau[0] == pytest.approx(d / (2 * v_max * (1 + d_max)), rel=1e-12)


def test_avoidance_declares_it_and_no_other_location_does():
    model = _model()
    locs = {loc.name: loc for loc in build_automaton(model).locations}
    assert locs["avoidance"].time_scale is not None
    assert locs["following"].time_scale is None and locs["rendezvous"].time_scale is None
