"""Closed-form test systems shared by the hybrid tests."""

import numpy as np

import hybrid


def position(t, x, p):
    return x[0]


def velocity(t, x, p):
    return x[1]


def temperature(t, x, p):
    return x[0]


def bouncing_ball():
    """Bouncing ball: fall under gravity, impact resets v -> -e v (params ``g``, ``e``)."""
    return hybrid.Automaton(
        "ball",
        locations=[hybrid.Location("fly", flow=lambda t, x, p: [x[1], -p["g"]])],
        edges=[hybrid.Edge("fly", "fly", name="bounce",
                           guard=hybrid.below(position, 0.0) & hybrid.below(velocity, 0.0),
                           reset=lambda t, x, p: [0.0, -p["e"] * x[1]])])


def thermostat(low=18.0, high=22.0, name="th"):
    """Heater off: x' = -x; on: x' = 30 - x; hysteresis between low and high."""
    return hybrid.Automaton(name, [
        hybrid.Location("off", flow=lambda t, x, p: [-x[0]]),
        hybrid.Location("on", flow=lambda t, x, p: [30.0 - x[0]]),
    ], [
        hybrid.Edge("off", "on", hybrid.below(temperature, low), name="heat"),
        hybrid.Edge("on", "off", hybrid.above(temperature, high), name="cool"),
    ])


def relay(amplitude):
    """x' = -sign(x) + a sin t: slides on x = 0 while |a sin t| <= 1."""
    return hybrid.Automaton("relay", [hybrid.Location(
        "on", flow=lambda t, x, p, s: [-s[0] + amplitude * np.sin(t)],
        surfaces=[lambda t, x, p: x[0]], surface_names=["x"])])


def rel_err(a, b, rtol=1e-8, atol=1e-12):
    """Error normalised as in scipy's tests: |a - b| / (atol + rtol |b|)."""
    return np.max(np.abs(np.asarray(a) - np.asarray(b)) / (atol + rtol * np.abs(np.asarray(b))))
