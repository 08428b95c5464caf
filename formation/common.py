"""Helpers shared by every ``formation`` subcommand.

A command module (see :mod:`formation.commands`) builds its parser from the
``add_*`` functions and runs through the others, so that every command treats
scenarios, outputs, budgets, progress and JSON the same way:

Parser pieces
    `add_scenario_argument` (positional ``SCENARIO``), `add_scenario_options`
    (``--set NAME=VALUE`` repeatable, ``--semantics``, ``--duration``,
    ``--seed``; each optional), `add_output_options` (``--out DIR``,
    ``--force``), `add_budget_option` (``--max-trace-mb``), `add_json_option`
    (``--json``), `add_progress_option` (``--progress/--no-progress``).
Scenario
    `scenario_overrides` (the ``--set``/``--duration``/``--seed``/
    ``--semantics`` dict; a duplicated ``--set NAME`` is a `UsageError`),
    `load_scenario` (load once, per command).
Budget and progress
    `estimate_run` (samples, state size, trace bytes, work of a run, from
    the scenario alone), `check_budget` (refuse before any work what exceeds
    ``--max-trace-mb``), `wants_progress` (a bar for work that lasts more
    than a few seconds, decided by samples x followers), `campaign_progress`
    (a campaign's bar: on a terminal).
Outputs
    `output_dir` (``with output_dir(args, "simulate") as tmp:``: the
    destination is checked before the work, the folder appears whole or not
    at all; :func:`hybrid.atomic.atomic_output_dir` does the work),
    `load_trace` (a run folder or a ``trace.npz``).
Printing
    `print_json` (the project's JSON policy, :mod:`hybrid.jsonio`), `error`
    (one ``formation CMD: error: ...`` line on stderr).

Errors raised here (`UsageError`) and by the lower packages
(``ScenarioError``, ``ParameterError``, ``TraceFormatError``,
``DeclarationError``, :class:`hybrid.atomic.OutputError`) are turned into
exit status 2 by :func:`formation.cli.main` alone; commands never catch them.
"""

from __future__ import annotations

import argparse
import math
import sys
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path

import hybrid
from formation_model import scenario as scenario_mod
from hybrid.atomic import atomic_output_dir
from hybrid.jsonio import dumps

__all__ = ["UsageError", "add_scenario_argument", "add_scenario_options", "add_output_options",
           "add_budget_option", "add_json_option", "add_progress_option", "scenario_overrides",
           "load_scenario", "RunEstimate", "estimate_run", "check_budget", "wants_progress", "campaign_progress",
           "output_dir", "load_trace", "print_json", "error", "MAX_TRACE_MB", "PROGRESS_WORK",
           "STATES_PER_FOLLOWER"]

#: Default limit on a trace's estimated size [MB].  A trace is held in memory
#: while it is simulated, then saved, and a report holds several signals of the
#: same length besides: 1 GB keeps a run well inside an ordinary machine's
#: memory, and is 600 times the ``paper`` scenario's 1.6 MB.
MAX_TRACE_MB = 1024.0

#: Work (samples x followers) above which a progress bar is shown.  Measured
#: on the ``paper`` scenario (3 followers, 6000 samples, 18 000 units): about
#: 2 s sampled and 10 s continuous; 20 000 units is therefore "a few seconds"
#: in sampled time.  Continuous runs cost about five times more per unit
#: (root finding, sliding), hence `_CONTINUOUS_COST`.
PROGRESS_WORK = 20_000
_CONTINUOUS_COST = 5

#: Continuous states per follower in :meth:`formation_model.FormationModel.initial_state`:
#: the pose ``(x_i, y_i, theta_i)`` and the differentiator's ``xi_1, xi_2`` on
#: ``(x_L, y_L, theta_L)`` (section 3.1).  Not read from a model: building one
#: allocates the disturbance table, itself proportional to the duration (a
#: test holds this constant to the width of a real trace).
STATES_PER_FOLLOWER = 9

#: Bytes a trace stores per sample besides the state: time ``t`` (float64) and
#: jump count ``j`` (int64), see :class:`hybrid.Trace`.
_SAMPLE_OVERHEAD_BYTES = 16
#: Bytes of one state component and one agent's mode index (float64, int64).
_STATE_BYTES = 8
_MODE_BYTES = 8


class UsageError(ValueError):
    """A command line that cannot be honoured (a duplicated ``--set``, an
    option that does not apply to the target, a run over its budget)."""


# -- parser pieces -------------------------------------------------------------------------


def add_scenario_argument(p: argparse.ArgumentParser) -> None:
    """Add the positional ``SCENARIO`` (``'paper'`` or a TOML file)."""
    p.add_argument("scenario", metavar="SCENARIO", help="'paper' or a path to a TOML file")


def add_scenario_options(p: argparse.ArgumentParser, *, semantics: bool = True, duration: bool = True,
                         seed: bool = True) -> None:
    """Add ``--set NAME=VALUE`` (repeatable) and, if asked, ``--semantics``,
    ``--duration T`` [s] and ``--seed S``; all default to the scenario's."""
    if semantics:
        p.add_argument("--semantics", choices=("continuous", "sampled"), default=None,
                       help="execution semantics (default: the scenario's)")
    if duration:
        p.add_argument("--duration", type=float, default=None, metavar="T", help="simulated time, s")
    if seed:
        p.add_argument("--seed", type=int, default=None, metavar="S", help="seed of the disturbances")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="override a parameter, variant (denominator=corrected) or solver option "
                        "(solver.rtol=1e-7); repeatable, each NAME at most once")


def add_output_options(p: argparse.ArgumentParser) -> None:
    """Add ``--out DIR`` (required) and ``--force``."""
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder; appears complete or not at all; an earlier output of the same "
                        "command is replaced as a whole")
    p.add_argument("--force", action="store_true",
                   help="replace DIR even if it is a non-empty folder of another kind")


def add_budget_option(p: argparse.ArgumentParser) -> None:
    """Add ``--max-trace-mb MB`` (default `MAX_TRACE_MB`)."""
    p.add_argument("--max-trace-mb", type=float, default=MAX_TRACE_MB, metavar="MB",
                   help=f"refuse a run whose trace is estimated above MB megabytes (default {MAX_TRACE_MB:g})")


def add_json_option(p: argparse.ArgumentParser) -> None:
    """Add ``--json`` (print the JSON document instead of the tables)."""
    p.add_argument("--json", action="store_true", help="print the JSON document")


def add_progress_option(p: argparse.ArgumentParser) -> None:
    """Add ``--progress``/``--no-progress`` (default: decided by `wants_progress`)."""
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show a progress bar on stderr (default: for long work, on a terminal)")


# -- scenario ------------------------------------------------------------------------------


def scenario_overrides(args: argparse.Namespace) -> dict:
    """The overrides of a command line: ``--set`` entries, then ``--duration``,
    ``--seed`` and ``--semantics`` (which win over a ``--set`` of the same name).

    Raises
    ------
    ScenarioError
        A ``--set`` without ``=``.
    UsageError
        The same NAME given twice by ``--set``.
    """
    out: dict = {}
    for text in getattr(args, "set", None) or []:
        name, value = scenario_mod.parse_override(text)
        if name in out:
            raise UsageError(f"--set {name}: given twice ({out[name]!r} and {value!r}); give each NAME once")
        out[name] = value
    for name in ("duration", "seed", "semantics"):
        value = getattr(args, name, None)
        if value is not None:
            out[name] = value
    return out


def load_scenario(args: argparse.Namespace, source: str | None = None):
    """Load and validate the command's scenario (``args.scenario`` unless
    ``source`` is given) with its overrides; call it once per command.

    The scenario's warnings (starts within ``lambda``, an obstacle on the
    leader's path) are printed on stderr, one line each.

    Returns
    -------
    formation_model.Scenario

    Raises
    ------
    ScenarioError, UsageError
    """
    sc = scenario_mod.load(args.scenario if source is None else source, overrides=scenario_overrides(args))
    for text in sc.warnings:  # reported, not refused (issue 11): one line each, before the work
        print(f"formation: warning: {text}", file=sys.stderr)
    return sc


# -- budget and progress -------------------------------------------------------------------


@dataclass(frozen=True)
class RunEstimate:
    """Size of a run, estimated from its scenario before it starts.

    Attributes
    ----------
    samples : float
        Stored samples: ``floor(duration / t_s) + 1`` (both semantics store
        the state on the grid ``k t_s``; events add a few more). A float, so
        that absurd durations do not overflow.
    state_size : int
        Components of the continuous state, ``STATES_PER_FOLLOWER * N_followers``.
    n_followers : int
    trace_bytes : float
        ``samples * (16 + 8 state_size + 8 n_followers)`` [bytes].
    work : float
        ``samples * n_followers``, times `_CONTINUOUS_COST` in continuous time:
        the unit of `PROGRESS_WORK`.
    """

    samples: float
    state_size: int
    n_followers: int
    trace_bytes: float
    work: float

    @property
    def trace_mb(self) -> float:
        """`trace_bytes` in MB (1e6 bytes)."""
        return self.trace_bytes / 1e6


def estimate_run(sc, semantics: str | None = None) -> RunEstimate:
    """Estimate a run of scenario ``sc`` (see `RunEstimate`); nothing is simulated.

    Parameters
    ----------
    sc : formation_model.Scenario
    semantics : {'continuous', 'sampled'}, optional
        Default: the scenario's.
    """
    semantics = semantics or sc.semantics
    samples = math.floor(sc.duration / sc.params["t_s"]) + 1.0 if math.isfinite(sc.duration / sc.params["t_s"]) \
        else math.inf
    state_size = STATES_PER_FOLLOWER * sc.n_followers
    n = sc.n_followers
    trace_bytes = samples * (_SAMPLE_OVERHEAD_BYTES + _STATE_BYTES * state_size + _MODE_BYTES * n)
    work = samples * n * (_CONTINUOUS_COST if semantics == "continuous" else 1)
    return RunEstimate(float(samples), state_size, n, float(trace_bytes), float(work))


def check_budget(sc, max_trace_mb: float, semantics: str | None = None) -> RunEstimate:
    """Refuse a run whose trace would exceed ``max_trace_mb``, before it starts.

    Returns
    -------
    RunEstimate

    Raises
    ------
    UsageError
        With the estimate (samples, state size, MB) and the option that
        raises the limit.
    """
    if not (max_trace_mb > 0 and math.isfinite(max_trace_mb)):
        raise UsageError(f"--max-trace-mb {max_trace_mb!r}: must be a positive finite number of megabytes")
    est = estimate_run(sc, semantics)
    if not est.trace_mb <= max_trace_mb:
        raise UsageError(
            f"the run is too large: duration {sc.duration:g} s / t_s {sc.params['t_s']:g} s = "
            f"{est.samples:.3g} samples x {est.state_size} states -> a trace of about {est.trace_mb:.3g} MB, "
            f"above the limit of {max_trace_mb:g} MB (raise it with --max-trace-mb, or shorten --duration)")
    return est


def wants_progress(est: RunEstimate, args: argparse.Namespace | None = None, stream=None) -> bool:
    """Whether to show a progress bar for a run of size ``est``.

    ``--progress``/``--no-progress`` decide when given; otherwise a bar is
    shown when the work exceeds `PROGRESS_WORK` and ``stream`` (default
    ``sys.stderr``, where tqdm writes) is a terminal.
    """
    choice = getattr(args, "progress", None) if args is not None else None
    if choice is not None:
        return bool(choice)
    return est.work > PROGRESS_WORK and _on_terminal(stream)


def campaign_progress(args: argparse.Namespace, stream=None) -> bool:
    """Whether a campaign (many runs: always more than a few seconds) shows its bar:
    ``--progress``/``--no-progress`` when given, else when ``stream`` (default
    ``sys.stderr``) is a terminal."""
    choice = getattr(args, "progress", None)
    return bool(choice) if choice is not None else _on_terminal(stream)


def _on_terminal(stream=None) -> bool:
    """Whether ``stream`` (default ``sys.stderr``, where tqdm writes) is a terminal."""
    stream = sys.stderr if stream is None else stream
    return bool(getattr(stream, "isatty", lambda: False)())


# -- outputs -------------------------------------------------------------------------------


def output_dir(args: argparse.Namespace, kind: str) -> AbstractContextManager[Path]:
    """``with output_dir(args, kind) as tmp:`` write the command's outputs into ``tmp``.

    ``args.out`` is checked at once (before the work); the folder replaces
    ``args.out`` as a whole when the block ends without error (see
    :func:`hybrid.atomic.atomic_output_dir`; ``args.force`` accepts replacing
    a folder of another kind).
    """
    return atomic_output_dir(args.out, kind, force=getattr(args, "force", False))


def load_trace(path) -> hybrid.Trace:
    """Load ``path/trace.npz`` (``path`` a run folder) or ``path`` itself.

    Raises
    ------
    hybrid.TraceFormatError
        Missing, unreadable or invalid trace (see :meth:`hybrid.Trace.load`),
        a parameter record the model refuses
        (:func:`formation_model.scenario.validate_record`), or arrays not
        as wide as that record's followers (``x`` ``STATES_PER_FOLLOWER * n``
        columns, ``modes`` ``n``, as many agents).
    """
    path = Path(path)
    file = path / "trace.npz" if path.is_dir() else path
    if not file.is_file():
        raise hybrid.TraceFormatError(f"{file} does not exist (expected a folder written by "
                                      "'formation simulate' or its trace.npz)")
    trace = hybrid.Trace.load(file)
    try:  # a record the model cannot run (a missing key, a value it refuses) is not a trace of it
        sc = scenario_mod.validate_record(trace.params, semantics=(trace.semantics or {}).get("name"))
    except scenario_mod.ScenarioError as exc:
        raise hybrid.TraceFormatError(f"{file}: parameter record: {exc}") from None
    _check_widths(file, trace, sc.n_followers)
    return trace


def _check_widths(file, trace: hybrid.Trace, n: int) -> None:
    """Refuse a trace whose arrays are not as wide as the scenario it records.

    :meth:`hybrid.Trace.load` checks a trace against itself (lengths, modes
    against its agents); only the model knows that ``n`` followers have
    ``STATES_PER_FOLLOWER * n`` states.  A narrower ``x`` passed ``formation
    zeno`` unnoticed and crashed the report's figures (issue 17).  Equal
    lengths of ``t``, ``j``, ``x``, ``modes`` are checked by the load.
    """
    want = {"x": (STATES_PER_FOLLOWER * n, trace.x), "modes": (n, trace.modes)}
    for name, (width, arr) in want.items():
        if arr.ndim != 2 or arr.shape[1] != width:
            raise hybrid.TraceFormatError(
                f"{file}: array {name} has shape {arr.shape}; the scenario it records has {n} followers, "
                f"so {name} must have {width} columns")
    if len(trace.agents) != n:
        raise hybrid.TraceFormatError(f"{file}: {len(trace.agents)} agents for the {n} followers of the scenario "
                                      "it records")


# -- printing ------------------------------------------------------------------------------


def print_json(doc, out=None) -> None:
    """Print ``doc`` as indented JSON under the project's policy (non-finite -> ``null``)."""
    (sys.stdout if out is None else out).write(dumps(doc, indent=2) + "\n")


def error(command: str | None, message: str) -> None:
    """Write the one line ``formation COMMAND: error: MESSAGE`` on stderr."""
    prefix = f"formation {command}" if command else "formation"
    first = " ".join(str(message).split())  # one line, whatever the message holds
    print(f"{prefix}: error: {first}", file=sys.stderr)
