"""One run of a campaign as a scenario file.

The campaign folder's ``campaign.json`` holds the spec; the scenario of run
``k`` is rebuilt by :func:`campaigns.jobs.scenario_of_run`, the function the
run itself used, with the campaign's semantics written into it, and saved by
:func:`formation_model.scenario.dump` (floats by ``repr``: exact).

Where the scenario may go (issue 17): never onto or into an entry of the
campaign folder (``runs.csv``, ``campaign.json``, the store, ..., even with
``force``: a later export would read TOML as ``runs.csv``); elsewhere inside
the campaign folder (a new name, or a scenario exported there before), or
onto an existing file that is not a scenario written by the tool, only with
``force``.
"""

from __future__ import annotations

import csv
import json
import os
import re
from pathlib import Path

from formation_model import scenario as scenario_mod

from .jobs import EXPLICIT_POINT_KINDS, CampaignSpec, scenario_of_run
from .store import StoreError

__all__ = ["export_run", "load_spec", "check_export_path"]

#: First line of a file written by :func:`formation_model.scenario.to_toml`:
#: such a file is an earlier export and may be replaced.
_SCENARIO_HEADER = re.compile(rb"^# scenario .*, written by formation_model\.scenario\.to_toml\r?$")
#: Bytes read to find that first line (a header is one short line; the file
#: could be anything, even large).
_HEADER_BYTES = 4096
#: Errors of rebuilding a spec from a document of the wrong shape (a missing
#: key, a number where a list belongs, an unknown field).
_SHAPE_ERRORS = (KeyError, TypeError, ValueError, AttributeError, IndexError)


def load_spec(campaign_dir):
    """The :class:`campaigns.jobs.CampaignSpec` of a campaign folder.

    Raises
    ------
    StoreError
        No ``campaign.json`` there, or one that is not JSON or not a
        campaign's (the message names the file).
    """
    path = Path(campaign_dir) / "campaign.json"
    if not path.is_file():
        raise StoreError("DIR", str(campaign_dir), "has no campaign.json (not a folder of formation ensemble/sweep)")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise StoreError("DIR", str(campaign_dir), f"{path} is not JSON ({exc}); it was not written by "
                         "formation ensemble/sweep") from None
    try:
        return CampaignSpec.from_dict(doc["spec"])
    except _SHAPE_ERRORS as exc:
        raise StoreError("DIR", str(campaign_dir), f"{path} is not a campaign document (its 'spec' does not "
                         f"describe a campaign: {type(exc).__name__} {exc})") from None


def _run_indices(campaign_dir):
    """The run indices of ``runs.csv`` (first column), ``[]`` without the file."""
    path = Path(campaign_dir) / "runs.csv"
    if not path.is_file():
        return []
    try:
        return [int(line.split(",", 1)[0]) for line in path.read_text(encoding="utf-8").splitlines()[1:]]
    except (ValueError, UnicodeDecodeError):
        raise StoreError("DIR", str(campaign_dir), f"{path} is not a runs table (its first column is not "
                         "run indices); it was not written by formation ensemble/sweep") from None


def _given_point(campaign_dir, spec, k):
    """The point of run ``k`` from ``runs.csv`` when the campaign's points were given
    (:data:`campaigns.jobs.EXPLICIT_POINT_KINDS`: rare events, sensitivity), else ``None``."""
    if spec.kind not in EXPLICIT_POINT_KINDS:
        return None
    names = spec.schema.space
    with open(Path(campaign_dir) / "runs.csv", encoding="utf-8", newline="") as fh:
        for row in csv.DictReader(fh):
            if int(row["run"]) == k:
                return [float(row[n]) for n in names]
    return None


def _written_scenario(path: Path) -> bool:
    """Whether ``path`` is a file whose first line is the header of `to_toml`."""
    try:
        with open(path, "rb") as fh:
            first = fh.read(_HEADER_BYTES).split(b"\n", 1)[0]
    except OSError:
        return False
    return bool(_SCENARIO_HEADER.match(first))


def check_export_path(campaign_dir, out, force=False) -> Path:
    """Check where an exported scenario may be written, before writing.

    Parameters
    ----------
    campaign_dir : path-like
        The campaign folder.
    out : path-like
        The scenario file to write.
    force : bool
        Accept a path inside the campaign folder (not one of its files), or
        replacing an existing file that is not a scenario the tool wrote.

    Returns
    -------
    pathlib.Path
        ``out`` as given.

    Raises
    ------
    StoreError
        ``out`` is a file of the campaign or inside its store (always), a
        folder, under a file; inside the campaign folder or onto a foreign
        file (without ``force``).
    """
    out = Path(out)
    # Real paths: 'ref/../ref/runs.csv' and a link into the folder are the campaign's files too.
    camp = Path(os.path.realpath(campaign_dir))
    dest = Path(os.path.realpath(out))
    if dest == camp or camp in dest.parents:
        top = dest.relative_to(camp).parts
        entry = camp / top[0] if top else camp
        # Whatever the campaign folder holds is the campaign's (its store, runs.csv, figures, ...),
        # except a scenario exported there before: replacing it with another export is harmless.
        earlier_export = entry == dest and dest.is_file() and _written_scenario(dest)
        if not top or (entry.exists() and not earlier_export):
            raise StoreError("--out", str(out), f"is {'the campaign folder' if not top else 'a file of the campaign'} "
                             f"in {str(campaign_dir)!r}: it is never overwritten, even with --force; write the "
                             "scenario outside the campaign folder")
        if not force:
            raise StoreError("--out", str(out), f"lies inside the campaign folder {str(campaign_dir)!r}: write "
                             "the scenario outside it, or pass --force")
    if dest.is_dir():
        raise StoreError("--out", str(out), "is a folder; name the scenario file to write (FILE.toml)")
    for parent in dest.parents:
        if parent.exists():
            if not parent.is_dir():
                raise StoreError("--out", str(out), f"is under {str(parent)!r}, which is a file")
            break
    if dest.exists() and not force and not _written_scenario(dest):
        raise StoreError("--out", str(out), "exists and is not a scenario written by formation export: choose "
                         "another file, or pass --force to replace it")
    return out


def export_run(campaign_dir, k, out, force=False):
    """Write the scenario of run ``k`` of a campaign to ``out`` (TOML).

    Parameters
    ----------
    campaign_dir : path-like
    k : int
        A run index of the campaign's ``runs.csv``.
    out : path-like
        The scenario file; see `check_export_path`.
    force : bool
        See `check_export_path`.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    StoreError
        Not a campaign folder (no, garbage or wrong-shape ``campaign.json``,
        an unreadable ``runs.csv``), ``k`` not a run of it, or ``out`` not
        a place for the scenario (`check_export_path`), or it could not be
        written there (the message names ``out``, never a temporary file).
    """
    spec = load_spec(campaign_dir)
    runs = _run_indices(campaign_dir)
    if isinstance(k, bool) or not isinstance(k, int) or k not in runs:
        have = f"runs {runs[0]} .. {runs[-1]}" if runs else "no runs"
        raise StoreError("--run", k, f"is not a run of this campaign (runs.csv has {have})")
    check_export_path(campaign_dir, out, force)
    where = Path(campaign_dir) / "campaign.json"
    try:
        sc = scenario_of_run(spec, k, _given_point(campaign_dir, spec, k)).scenario
        sc = scenario_mod.with_overrides(sc, {"semantics": spec.semantics})
    except scenario_mod.ScenarioError as exc:  # the spec's scenario, not the user's: name the file
        raise StoreError("DIR", str(campaign_dir), f"{where}: the scenario of run {k} is invalid ({exc})") from None
    except _SHAPE_ERRORS as exc:
        raise StoreError("DIR", str(campaign_dir), f"{where} is not a campaign document (its spec rebuilds no "
                         f"scenario: {type(exc).__name__} {exc})") from None
    try:
        return scenario_mod.dump(sc, out)
    except OSError as exc:  # the atomic write's message names its temporary file, not the user's path
        raise StoreError("--out", str(out), f"cannot be written ({exc.strerror or exc})") from None
