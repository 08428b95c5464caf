"""Atomic predicates and the guards built from them.

A guard is a boolean formula over *atomic predicates* ``fn(t, x, p) <= level``
(`below`) or ``fn(t, x, p) >= level`` (`above`). Keeping the atoms explicit is
what lets the engine watch their zero crossings as integration events and
lets the static analysis compare thresholds of hysteresis pairs.

Every atom is reduced to a *violation* ``g(t, x, p)`` that is ``<= 0`` exactly
when the atom holds: ``g = fn - level`` for `below`, ``g = level - fn`` for
`above`. For a family of agents (``Automaton(copies=n)``) ``fn`` returns an
array of shape ``(n,)`` and so does ``g``.
"""

import numpy as np

__all__ = ["Guard", "Atom", "below", "above"]


class Guard:
    """Base class of guard formulas; combine with ``&``, ``|`` and ``~``."""

    def __and__(self, other):
        return _And(self, _as_guard(other))

    def __or__(self, other):
        return _Or(self, _as_guard(other))

    def __invert__(self):
        return _Not(self)

    def atoms(self):
        """Return the distinct atoms of the formula, in order of appearance."""
        seen, out = set(), []
        for atom in self._atoms():
            if id(atom) not in seen:
                seen.add(id(atom))
                out.append(atom)
        return out

    def holds(self, t, x, p, tol=0.0, cache=None):
        """Evaluate the guard.

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (n_state,)
            State.
        p : dict
            Parameters.
        tol : float, optional
            An atom counts as holding when its violation is ``<= tol``. The
            engine uses a small positive value at event instants, where the
            atom that stopped the integration sits at zero up to the root
            finder's accuracy.
        cache : dict, optional
            What is already known at ``(t, x)``: ``id(fn) -> fn(t, x, p)``
            (atoms sharing a function, a hysteresis pair, evaluate it once)
            and ``(id(atom), tol) -> holds`` (an atom in several guards is
            decided once). Valid for one point only.

        Returns
        -------
        bool or ndarray of bool
            One value per copy for a family of agents.
        """
        cache = {} if cache is None else cache
        return self._holds(t, x, p, tol, cache)

    def truth(self, violation, tol=0.0):
        """Evaluate the formula from given atom violations.

        Parameters
        ----------
        violation : callable
            ``violation(atom) -> float or ndarray``, the atom's ``g`` at the
            point of interest (the engines compute it once per atom, for a
            batch of runs at once in sampled time).
        tol : float, optional
            As in `holds`.

        Returns
        -------
        bool or ndarray of bool
            Broadcast over the shapes of the violations.
        """
        return self._truth(violation, tol)

    def conjuncts(self):
        """Atoms of a pure conjunction, or None if the formula has ``|``/``~``."""
        return None


def _as_guard(g):
    if not isinstance(g, Guard):
        raise TypeError(f"guard: expected a Guard built with below()/above(), got {g!r}")
    return g


class Atom(Guard):
    """Atomic predicate ``fn(t, x, p) <= level`` or ``>= level``.

    Parameters
    ----------
    fn : callable
        ``fn(t, x, p) -> float`` (or array of shape ``(copies,)``).
    level : float, array_like or callable
        Threshold; a callable is evaluated as ``level(p)``.
    sense : {'below', 'above'}
    name : str, optional
        Text used in labels and event tables; defaults to ``fn.__name__``.
    """

    def __init__(self, fn, level, sense, name=None):
        if not callable(fn):
            raise TypeError(f"atom fn: expected a callable fn(t, x, p), got {fn!r}")
        if sense not in ("below", "above"):
            raise ValueError(f"atom sense: {sense!r} is not 'below' or 'above'")
        if not callable(level):
            _check_level(level, name or getattr(fn, "__name__", "g"))
        self.fn = fn
        self.level = level
        self.sense = sense
        # Thresholds are evaluated once per parameter dict: the engine hands
        # every run its own copy, which callbacks never modify (rule 5).
        self._level_cache = (None, None)
        fname = getattr(fn, "__name__", "g")
        self.name = name or ("g" if fname == "<lambda>" else fname)

    def level_value(self, p):
        """Threshold for parameters ``p`` (float or array)."""
        if self._level_cache[0] is p:
            return self._level_cache[1]
        lev = self.level(p) if callable(self.level) else self.level
        lev = np.asarray(lev, dtype=float) if np.ndim(lev) else float(lev)
        self._level_cache = (p, lev)
        return lev

    def violation(self, t, x, p, cache=None):
        """``g(t, x, p)``: non-positive exactly when the atom holds."""
        if cache is None:
            val = self.fn(t, x, p)
        else:
            key = id(self.fn)
            if key not in cache:
                cache[key] = self.fn(t, x, p)
            val = cache[key]
        lev = self.level_value(p)
        return val - lev if self.sense == "below" else lev - val

    def _atoms(self):
        yield self

    def _holds(self, t, x, p, tol, cache):
        # an atom shared by several guards (the edges into one location)
        # is decided once per point and tolerance
        key = (id(self), tol)
        held = cache.get(key)
        if held is None:
            held = cache[key] = self.violation(t, x, p, cache) <= tol
        return held

    def _truth(self, violation, tol):
        return violation(self) <= tol

    def conjuncts(self):
        return [self]

    def __str__(self):
        op = "<=" if self.sense == "below" else ">="
        lev = self.level
        if callable(lev):
            lev = getattr(lev, "__name__", "level")
            lev = "level" if lev == "<lambda>" else lev
        elif np.ndim(lev):
            lev = "[" + ", ".join(f"{v:g}" for v in np.ravel(lev)) + "]"
        else:
            lev = f"{lev:g}"
        return f"{self.name} {op} {lev}"


def _check_level(level, atom):
    """Refuse a threshold that is not a finite number or array of them: a
    NaN level makes the comparison always false, so the guard never fires."""
    rule = "must be a number, an array of numbers or a callable level(p)"
    if isinstance(level, (str, bytes)):
        raise ValueError(f"atom {atom!r} level: {level!r} {rule}")
    try:
        lev = np.asarray(level, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"atom {atom!r} level: {level!r} {rule}") from None
    if not np.all(np.isfinite(lev)):
        raise ValueError(f"atom {atom!r} level: {level!r} must be finite (a NaN or infinite "
                         "threshold makes a guard that never or always holds)")


class _Binary(Guard):
    op = None
    symbol = ""

    def __init__(self, a, b):
        self.a, self.b = a, b

    def _atoms(self):
        yield from self.a._atoms()
        yield from self.b._atoms()

    def _holds(self, t, x, p, tol, cache):
        return self.op(self.a._holds(t, x, p, tol, cache), self.b._holds(t, x, p, tol, cache))

    def _truth(self, violation, tol):
        return self.op(self.a._truth(violation, tol), self.b._truth(violation, tol))

    def __str__(self):
        return f"({self.a}) {self.symbol} ({self.b})"


class _And(_Binary):
    op = staticmethod(np.logical_and)
    symbol = "&"

    def conjuncts(self):
        a, b = self.a.conjuncts(), self.b.conjuncts()
        return None if a is None or b is None else a + b


class _Or(_Binary):
    op = staticmethod(np.logical_or)
    symbol = "|"


class _Not(Guard):
    def __init__(self, a):
        self.a = a

    def _atoms(self):
        yield from self.a._atoms()

    def _holds(self, t, x, p, tol, cache):
        # The tolerance widens the inner atoms; negating keeps the edge
        # conservative (an atom at zero is "held", so its negation is not).
        return np.logical_not(self.a._holds(t, x, p, tol, cache))

    def _truth(self, violation, tol):
        return np.logical_not(self.a._truth(violation, tol))

    def __str__(self):
        return f"~({self.a})"


def below(fn, level=0.0, name=None):
    """Atomic predicate ``fn(t, x, p) <= level``.

    Examples
    --------
    >>> g = below(lambda t, x, p: x[0], 0.0) & below(lambda t, x, p: x[1], 0.0)
    """
    return Atom(fn, level, "below", name)


def above(fn, level=0.0, name=None):
    """Atomic predicate ``fn(t, x, p) >= level``."""
    return Atom(fn, level, "above", name)
