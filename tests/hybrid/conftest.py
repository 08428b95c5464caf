import pytest

import hybrid
from hybrid_systems import position, velocity


@pytest.fixture
def ball():
    """Bouncing ball: fall under gravity, impact resets v -> -e v."""
    return hybrid.Automaton(
        "ball",
        locations=[hybrid.Location("fly", flow=lambda t, x, p: [x[1], -p["g"]])],
        edges=[hybrid.Edge("fly", "fly", name="bounce",
                           guard=hybrid.below(position, 0.0) & hybrid.below(velocity, 0.0),
                           reset=lambda t, x, p: [0.0, -p["e"] * x[1]])])
