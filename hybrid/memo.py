"""One cache for the callbacks of a model: the last few values of a pure function of a point.

The engine asks a model's callbacks (atoms, surfaces, control, plant) about
one point ``(t, x)`` several times: within a sample, the atoms, the surfaces,
the control and the first plant stage all receive the same state; the
Filippov combinations of continuous time evaluate the control and the plant
at one state with several side vectors and controls. A model that computes
shared parts once remembers them here (docs/design.md §4).

The contract: states recognised by array identity
---------------------------------------------------
A point ``(t, x)`` is recognised when ``t`` compares equal (``==``) to a
remembered key and ``x`` *is* the remembered array (``is``, not ``==``).
The engine hands one array to every callback of one point and never writes
into an array it has handed out (docs/interfaces.md states the rule on the
engine's side); a memo may therefore return what it computed for that
array. Entries keep their arrays alive, so the id of a remembered array
cannot be reused by another one.

With ``by_value=True`` a point is also recognised by the bytes of its state
(``x.tobytes()``): for callers that probe one state through several copies
(the Filippov rates ask each surface at its own copy of a perturbed state).
Bytes rather than ``==``, because ``0.0`` and ``-0.0`` compare equal yet may
give different results.

Keys that are not states (an instant alone, a mode array's bytes, the
indices of the runs of a batch) are passed as ``t`` with ``x`` left ``None``;
``None is None``, so such keys are recognised by ``==`` alone.

A hit returns the very object computed before: results never depend on what
a memo has seen, provided the function is pure and nobody writes into what it
returned.
"""

__all__ = ["Memo"]


class Memo:
    """The last ``size`` values of ``fn(t, x)``, most recent first.

    Parameters
    ----------
    fn : callable
        ``fn(t, x)`` (or ``fn(t)`` when called without ``x``), a pure
        function of the point.
    size : int
        Number of points remembered.
    by_value : bool
        Also recognise an equal state held in another array (its bytes).
        Each miss then costs an ``x.tobytes()``.

    Examples
    --------
    >>> import numpy as np
    >>> calls = []
    >>> m = Memo(lambda t, x: calls.append(t) or float(t + x.sum()))
    >>> x = np.ones(2)
    >>> m(1.0, x), m(1.0, x), len(calls)
    (3.0, 3.0, 1)
    """

    __slots__ = ("fn", "size", "by_value", "entries")

    def __init__(self, fn, size=1, by_value=False):
        self.fn = fn
        self.size = size
        self.by_value = by_value
        self.entries = []            # (t, x, bytes of x or None, value)

    def __call__(self, t, x=None):
        entries = self.entries
        for e in entries:
            if e[1] is x and e[0] == t:
                return e[3]
        key = None
        if self.by_value and x is not None:
            key = x.tobytes()
            for e in entries:
                if e[2] == key and e[0] == t:
                    return e[3]
        value = self.fn(t) if x is None else self.fn(t, x)
        entries.insert(0, (t, x, key, value))
        del entries[self.size:]
        return value

    def clear(self):
        """Forget every point."""
        self.entries.clear()
