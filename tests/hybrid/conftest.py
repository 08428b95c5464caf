import pytest

from hybrid_systems import bouncing_ball


@pytest.fixture
def ball():
    """Bouncing ball: fall under gravity, impact resets v -> -e v."""
    return bouncing_ball()
