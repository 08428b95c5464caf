"""Property: any override of any field is either a valid scenario or one ScenarioError.

A valid one round-trips through TOML exactly, and ``proofs.check`` accepts its record
(every paper condition is reported, none raises) with valid JSON output.
"""
import json
import math
import tomllib

from hypothesis import HealthCheck, given, settings, strategies as st

import proofs
from formation_model import scenario
from formation_model.scenario import FOLLOWER_PARAMS, SCALAR_PARAMS, SOLVER_KEYS, ScenarioError
from formation_model.variants import VARIANTS

NAMES = (SCALAR_PARAMS + FOLLOWER_PARAMS + tuple(f"solver.{k}" for k in SOLVER_KEYS)
         + tuple(VARIANTS) + ("seed", "duration", "semantics"))
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(-3.0, 3.0), st.integers(-5, 5),
                    st.sampled_from([0.0, -0.0, 1e-300, 1e308, -1.0, 1.0, 0.1 + 0.2]))
VALUES = st.one_of(NUMBERS, st.booleans(), st.text(max_size=5), st.none(),
                   st.lists(NUMBERS, max_size=4), st.sampled_from(sum(VARIANTS.values(), ())))
OVERRIDES = st.dictionaries(st.sampled_from(NAMES), VALUES, min_size=1, max_size=3)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(OVERRIDES)
def test_any_override_is_a_scenario_or_one_scenario_error(overrides):
    try:
        sc = scenario.load("paper", overrides)
    except ScenarioError as exc:
        assert exc.field and exc.rule and "\n" not in exc.rule
        return
    text = scenario.to_toml(sc)
    back = scenario.from_dict(tomllib.loads(text))
    assert back.record() == sc.record()
    res = proofs.check(sc.record(), sc.variants, lemmas=False, feasibility=False)
    doc = json.loads(res.to_json())
    assert len(doc["conditions"]) == len(res.conditions)
    for c in res.conditions:                       # a failed paper condition is a margin, not an error
        assert c.holds or not (c.margin > 0) or not math.isfinite(c.margin)
