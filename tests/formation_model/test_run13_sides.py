"""Run 13 of the committed continuous evidence: no robot frozen with its gate open.

Exported with ``formation export docs/evidence/continuous --run 13`` (before
the side invariant of hybrid/engine.py): from about t = 21.6 s followers 0
and 2 stood still for 3.3 s in ``avoidance`` with the gate of eq. 19 open,
the engine using the side of the closed gate (``v_i = 0``) while the gate
surface was positive, and the run ended ``stalled`` at 24.88 s.

Since U3 is continued across its exit guard (formation_model.geometry.fading_meeting)
the run ends ``stalled`` at 25.72 s for a reason of the model itself: the
meeting point of follower 0 (between the leader and an obstacle, weights
0.44 and 0.43) reaches the robot, ``d_c0 -> 0``, where ``gamma_bar_0`` of
eq. 18-19 is undefined; its ``gamma_0`` swings from -pi/4 to pi/4 within
1e-6 s and no side of its gate can be kept. Since the time scale of U3
bounds the steps near that singularity and the rates of a surface are
probed clear of U3's kinks (hybrid/engine.py, Time scales, Sliding), the run
finishes its 27 s. Its motion differs from 21.57 s on: there, with the
engine's time scales but the old probes, follower 0's gate could not be
decided (a probe of 1e-6 reached the clip of a participant's weight for one
side and not the other: equivalent value -1.39 against -0.78 from the
sides' rates), and the configuration of the old stall is not reached. Since the
sliding on a surface also ends where the state leaves it inside a step and
a guard that holds at a kink stop fires there (hybrid/engine.py, Sliding,
Kinks), it ends ``stalled`` at 23.78 s, the solver crawling where follower
0's time scale is below the step floor (its meeting point microns from the
robot). The test still accepts a stall only with the singularity as its
cause, read from the trace.
"""

from pathlib import Path

import numpy as np

from formation_model import FormationModel, scenario, simulate_scenario
from formation_model.model import AVOIDANCE

RUN13 = Path(__file__).resolve().parents[1] / "data" / "continuous_run13.toml"


def test_run13_no_follower_stands_still_with_its_gate_open():
    sc = scenario.load(str(RUN13), overrides={"duration": 27.0})
    tr = simulate_scenario(sc, semantics="continuous")
    model = FormationModel(tr.params)
    n = model.n
    if tr.status != "finished":
        # a stall is a property of the model only where a follower's meeting
        # point has reached the robot (gamma_bar undefined)
        assert tr.status == "stalled", tr.message
        # named by a surface ("follower[i]:gate_ca") or by its time scale ("follower[i] (avoidance)")
        named = [i for i in range(n) if f"follower[{i}]:" in tr.message or f"follower[{i}] (" in tr.message]
        assert named, tr.message
        d_c = model._avoid(float(tr.t[-1]), np.array(tr.x[-1]))[1][0]   # one run: row 0
        assert d_c[named[0]] < 1e-3, (tr.message, d_c)
    gate = np.array([model.s_gate_ca(t, x, tr.params) for t, x in zip(tr.t, tr.x)])
    open_avoiding = (tr.modes == AVOIDANCE) & (gate > 1e-6)
    for i in range(n):
        pose = tr.x[:, [i, n + i, 2 * n + i]]
        still = np.all(pose[1:] == pose[:-1], axis=1) & open_avoiding[1:, i] & (np.diff(tr.t) > 0)
        # eq. 19 with the gate open gives v_i = v_max > 0: a follower moves
        # between any two samples there
        assert not still.any(), (i, tr.t[1:][still][:5])
    assert int(np.sum(open_avoiding)) > 0        # the stretch in question is exercised
