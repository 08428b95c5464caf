"""One run of a campaign as a scenario file.

The campaign folder's ``campaign.json`` holds the spec; the scenario of run
``k`` is rebuilt by :func:`campaigns.jobs.scenario_of_run`, the function the
run itself used, with the campaign's semantics written into it, and saved by
:func:`formation_model.scenario.dump` (floats by ``repr``: exact).
"""

from __future__ import annotations

import json
from pathlib import Path

from formation_model import scenario as scenario_mod

from .jobs import CampaignSpec, scenario_of_run
from .store import StoreError

__all__ = ["export_run", "load_spec"]


def load_spec(campaign_dir):
    """The :class:`campaigns.jobs.CampaignSpec` of a campaign folder.

    Raises
    ------
    StoreError
        No ``campaign.json`` there.
    """
    path = Path(campaign_dir) / "campaign.json"
    if not path.is_file():
        raise StoreError("DIR", str(campaign_dir), "has no campaign.json (not a folder of formation ensemble/sweep)")
    return CampaignSpec.from_dict(json.loads(path.read_text())["spec"])


def export_run(campaign_dir, k, out):
    """Write the scenario of run ``k`` of a campaign to ``out`` (TOML).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    StoreError
        Not a campaign folder, or ``k`` not a run of it.
    """
    spec = load_spec(campaign_dir)
    runs = [int(line.split(",", 1)[0]) for line in
            (Path(campaign_dir) / "runs.csv").read_text().splitlines()[1:]] \
        if (Path(campaign_dir) / "runs.csv").is_file() else []
    if isinstance(k, bool) or not isinstance(k, int) or k not in runs:
        raise StoreError("--run", k, f"is not a run of this campaign (runs.csv has runs "
                         f"{runs[0] if runs else '-'} .. {runs[-1] if runs else '-'})")
    sc = scenario_of_run(spec, k).scenario
    sc = scenario_mod.with_overrides(sc, {"semantics": spec.semantics})
    return scenario_mod.dump(sc, out)
