"""``formation check``: the admissibility report on stdout.

``formation_model/cli.py`` loads the scenario (exit status 2 for unusable
input) and calls :func:`check_command`.
"""
import sys

from .check import check

__all__ = ["check_command"]


def check_command(params: dict, variants: dict, as_json: bool, out=sys.stdout) -> int:
    """Print the check of a parameter set and return the exit status.

    Parameters
    ----------
    params : dict
        Scenario parameters (docs/interfaces.md).
    variants : dict
        Variant readings.
    as_json : bool
        Print the JSON document (:meth:`proofs.check.CheckResult.to_json`)
        instead of the tables.
    out : file-like
        Where to write.

    Returns
    -------
    int
        0 when every admissibility condition holds, 1 when one fails.  Lemma
        checks are reported but do not set the status: some of them test the
        paper's own hypotheses and fail for every parameter set
        (``dW_ca_estimate_unconditional``).

    Raises
    ------
    proofs.ParameterError
        The parameter or variant dict cannot be checked (the caller maps it
        to exit status 2).
    """
    res = check(params, variants)
    if as_json:
        out.write(res.to_json() + "\n")
        return 0 if res.holds else 1
    w = out.write
    w("variants: " + ", ".join(f"{k}={v}" for k, v in res.variants.items()) + "\n\n")
    w("derived quantities\n")
    for key, value in res.derived.items():
        w(f"  {key} = {value}\n")
    w("\nadmissibility conditions\n" + res.table() + "\n\n")
    w("lemma checks\n")
    for lem in res.lemmas:
        verdict = ("holds (proven)" if lem.proven else "holds (searched)") if lem.holds else \
            f"FAILS by {lem.violation:.6g} at {lem.counterexample}"
        w(f"  {lem.id} [{lem.equation}]: {verdict}\n    {lem.argument}\n")
    f = res.feasibility
    w("\njoint feasibility over " + ", ".join(f.free) + "\n")
    if f.feasible:
        w(f"  feasible; example: {f.example}\n")
    else:
        w("  NOT feasible; contradictions:\n")
        for c in f.contradictions:
            kind = "fails for every choice of the free parameters" if c["kind"] == "fixed" \
                else "cannot hold together"
            w(f"    {', '.join(c['conditions'])}: {kind}\n")
        w(f"  best choice for the other conditions: {f.example}\n")
    w(f"  ({f.method})\n")
    failed = res.failed
    w(f"\n{len(failed)} of {len(res.conditions)} conditions fail"
      + (f": {', '.join(failed)}" if failed else "") + "\n")
    return 0 if res.holds else 1
