"""Bouncing ball: a hybrid automaton whose impacts accumulate (Zeno).

One location ``fly`` (``h' = v``, ``v' = -g``) and one edge ``bounce``
(guard ``h <= 0 and v <= 0``, reset ``v -> -e v``). The impact times
accumulate at

    t_Z = sqrt(2 h0 / g) (1 + 2 e / (1 - e)),

which the engine estimates from the geometric tail of the inter-event
intervals and stops on (status ``zeno``) instead of hanging.

Run: ``python examples/bouncing_ball.py``. Each result line reads
``<quantity>: simulated <value> closed_form <value>``.
"""

import math

import hybrid

G, E, H0 = 9.81, 0.8, 1.0


def height(t, x, p):
    return x[0]


def velocity(t, x, p):
    return x[1]


ball = hybrid.Automaton(
    "ball",
    locations=[hybrid.Location("fly", flow=lambda t, x, p: [x[1], -p["g"]])],
    edges=[hybrid.Edge("fly", "fly", name="bounce",
                       guard=hybrid.below(height, 0.0) & hybrid.below(velocity, 0.0),
                       reset=lambda t, x, p: [0.0, -p["e"] * x[1]])])

trace = hybrid.simulate(ball, x0=[H0, 0.0], mode0="fly", t_span=(0.0, 10.0), params={"g": G, "e": E})

t1 = math.sqrt(2 * H0 / G)
print(f"status: {trace.status}")
print(f"first impact [s]: simulated {trace.events[0].t:.12g} closed_form {t1:.12g}")
# the k-th flight after an impact lasts 2 e^k v1 / g with v1 = sqrt(2 g h0)
t3 = t1 + sum(2 * E ** k * math.sqrt(2 * G * H0) / G for k in (1, 2))
print(f"third impact [s]: simulated {trace.events[2].t:.12g} closed_form {t3:.12g}")
t_z = t1 * (1 + 2 * E / (1 - E))
print(f"accumulation time [s]: simulated {trace.zeno.accumulation_time:.12g} closed_form {t_z:.12g}")
