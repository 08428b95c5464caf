"""A paper formula: a sympy expression paired with its numeric twin.

Every bound and envelope of :mod:`proofs.bounds` and :mod:`proofs.envelopes`
is a :class:`Formula`.  The expression is lambdified once, at import, so the
numeric twin costs a numpy call; it broadcasts over array arguments (a
trace's time axis, a parameter grid), as ``sympy.physics.control`` pairs each
figure with its ``*_numerical_data``.
"""
import numpy as np
import sympy as sp

__all__ = ["Formula"]


class Formula:
    """Sympy expression with a vectorized numeric twin.

    Parameters
    ----------
    name : str
        Short name, the paper's symbol in ASCII.
    expr : sympy.Expr
        The formula.
    args : sequence of sympy.Symbol
        Positional arguments of the numeric twin, in order.
    doc : str
        Numpydoc text (units, meaning, ``References`` line with the equation).

    Notes
    -----
    ``formula(*values)`` evaluates the twin with numpy broadcasting and
    returns a float array (0-d for scalar input).  ``formula.expr`` is the
    sympy expression.
    """

    def __init__(self, name, expr, args, doc):
        self.name = name
        self.expr = expr
        self.args = tuple(args)
        missing = expr.free_symbols - set(self.args)
        if missing:
            raise ValueError(f"{name}: symbols {sorted(map(str, missing))} are not arguments")
        self._twin = sp.lambdify(self.args, expr, "numpy")
        self.__doc__ = doc

    def __call__(self, *values):
        if len(values) != len(self.args):
            raise TypeError(f"{self.name} takes {len(self.args)} arguments "
                            f"({', '.join(map(str, self.args))}), got {len(values)}")
        arrays = [np.asarray(v, dtype=float) for v in values]
        with np.errstate(all="ignore"):
            out = self._twin(*arrays)
        return np.broadcast_to(np.asarray(out, dtype=float),
                               np.broadcast_shapes(*(a.shape for a in arrays))).copy() \
            if arrays else np.asarray(out, dtype=float)

    def __repr__(self):
        return f"Formula({self.name} = {self.expr})"
