"""A user-declared family of relays with a discontinuity surface (sliding).

``n`` identical agents (``Automaton(copies=n)``), agent ``i`` with state
``x_i`` and the relay law ``x_i' = -sign(x_i) + b_i``, ``|b_i| < 1``. The
surface ``s_i = x_i`` is declared on the location, so the engine decides at
``x_i = 0`` between crossing and sliding (Filippov): both sides point to
the surface, so agent ``i`` slides from

    t_i = x_i(0) / (1 - b_i)        (for x_i(0) > 0)

on, with the equivalent side value ``sigma_eq = b_i``. The flow is written
once, vectorized over the agents (``System(flow=...)``).

Run: ``python examples/sliding_family.py``. Each result line reads
``<quantity>: simulated <value> closed_form <value>``.
"""

import numpy as np

import hybrid

N = 4
X0 = np.array([1.0, 0.5, 2.0, 0.25])
B = np.array([0.0, 0.5, -0.5, 0.9])


def s(t, x, p):
    return x                           # one value per copy: the family's surfaces


relays = hybrid.Automaton("relay", [hybrid.Location("on", surfaces=[s], surface_names=["x"])], copies=N)


def flow(t, x, p, modes, sigma):
    # sigma: (n_agents, n_slots), the side (or equivalent value) of each surface
    return -sigma[:, 0] + np.asarray(p["b"])


system = hybrid.System(relays, flow=flow)
trace = hybrid.simulate(system, X0, "on", (0.0, 5.0), params={"b": B.tolist()},
                        semantics=hybrid.Continuous(rtol=1e-10, atol=1e-12))
print(f"status: {trace.status}")
for k, interval in enumerate(sorted(trace.sliding, key=lambda iv: iv.agent)):
    print(f"sliding start {interval.agent} [s]: simulated {interval.start:.12g} "
          f"closed_form {X0[k] / (1 - B[k]):.12g}")
print(f"final max |x| [-]: simulated {np.max(np.abs(trace.x[-1])):.3e} closed_form 0")
