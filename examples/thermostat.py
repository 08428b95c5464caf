"""Thermostat with hysteresis, in continuous time and as a sampled batch.

Heater ``off``: ``x' = -x``; ``on``: ``x' = 30 - x`` (degrees, seconds).
Edge ``heat`` when ``x <= low``, ``cool`` when ``x >= high``: two
thresholds, so the switching is never Zeno. From ``x0 = 20`` off:

    first heat at  ln(x0 / low),
    each heating   ln((30 - low) / (30 - high)),
    each cooling   ln(high / low).

Continuous semantics locates these instants to the solver's accuracy. The
sampled semantics (``t_s = 0.01``) finds them within one sample; a batch of
runs with different set points runs in one vectorized pass
(`hybrid.simulate_batch`, callbacks over all runs at once).

Run: ``python examples/thermostat.py``. Each result line reads
``<quantity>: simulated <value> closed_form <value>``; sampled lines also
give ``ts``.
"""

import math

import numpy as np

import hybrid


def temperature(t, x, p):
    return x[..., 0]        # (n_state,) alone, (m, n_state) in a batch


def thermostat(low, high):
    return hybrid.Automaton("th", [
        hybrid.Location("off", flow=lambda t, x, p: [-x[0]]),
        hybrid.Location("on", flow=lambda t, x, p: [30.0 - x[0]]),
    ], [
        hybrid.Edge("off", "on", hybrid.below(temperature, low), name="heat"),
        hybrid.Edge("on", "off", hybrid.above(temperature, high), name="cool"),
    ])


low, high = 18.0, 22.0
trace = hybrid.simulate(thermostat(low, high), [20.0], "off", (0.0, 5.0), params={},
                        semantics=hybrid.Continuous(rtol=1e-10, atol=1e-12))
times = [e.t for e in trace.events]
print(f"first heat [s]: simulated {times[0]:.12g} closed_form {math.log(20.0 / low):.12g}")
print(f"heating [s]: simulated {times[1] - times[0]:.12g} "
      f"closed_form {math.log((30.0 - low) / (30.0 - high)):.12g}")
print(f"cooling [s]: simulated {times[2] - times[1]:.12g} closed_form {math.log(high / low):.12g}")

# a batch of set points, one vectorized pass: thresholds are read per run
batch_aut = hybrid.Automaton("th", [hybrid.Location("off"), hybrid.Location("on")], [
    hybrid.Edge("off", "on", hybrid.below(temperature, lambda p: p["low"]), name="heat"),
    hybrid.Edge("on", "off", hybrid.above(temperature, lambda p: p["high"]), name="cool")])
system = hybrid.System(batch_aut, flow=lambda t, X, P, M, S: np.where(M == 1, 30.0 - X, -X), batched=True)
set_points = [(18.0, 22.0), (15.0, 25.0), (19.0, 21.0)]
ts = 0.01
traces = hybrid.simulate_batch(system, np.full((len(set_points), 1), 20.0), "off", (0.0, 5.0),
                               params=[{"low": lo, "high": hi} for lo, hi in set_points],
                               semantics=hybrid.Sampled(ts=ts))
for (lo, _hi), tr in zip(set_points, traces):
    print(f"sampled first heat low={lo:g} [s]: simulated {tr.events[0].t:.12g} "
          f"closed_form {math.log(20.0 / lo):.12g} ts {ts:g}")
