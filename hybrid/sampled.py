"""Sampled-data semantics: zero-order-hold runs of one declaration, batched.

`run_sampled` advances a batch of runs sample by sample (module docstring of
``hybrid/engine.py``, Batches): at each sample the urgent edges of every run
(the shared `_Run.fire`), then the held surfaces' sides and control, then one
sampling interval of the plant (`rk4_step`, or an adaptive solver run by
run). What a sample evaluates goes through one interface, `_Callbacks`, with
two strategies: `_BatchedCallbacks` (one evaluation per callback for all
active runs, ``System(batched=True)``) and `_PerRunCallbacks` (single-run
callbacks, once per run).
"""

import time as _time
from abc import ABC, abstractmethod

import numpy as np

from .batch import BatchParams
from .engine import PROGRESS_EVERY, _DictEval, _Progress, _Run, _Stop, integrate

__all__ = ["run_sampled", "rk4_step"]


class _SampledRun(_Run):
    """A run of a sampled batch: regular samples live in the batch's buffers;
    the run keeps the extra samples of its jumps, each after regular sample
    ``after[n]``."""

    pre_jump_sample = False

    def __init__(self, *args):
        super().__init__(*args)
        self.k = 0              # index of the current regular sample
        self.after = []

    def record(self, t, x):
        self.rec_t.append(t)
        self.rec_j.append(self.j)
        self.rec_x.append(np.array(x, dtype=float))
        self.rec_m.append(self.modes.copy())
        self.after.append(self.k)


class _RowEval:
    """Guards and resets of run ``b`` of a batched system: callbacks get the
    run's state as a batch of one ``(1, n_state)`` and its `BatchParams`.
    The first sweep reuses the batch's function values at this sample, and
    its candidate agents are those the batch's guard evaluation found."""

    def __init__(self, system, P1, prefill, agents):
        self.sys, self.P1 = system, P1
        self._prefill = prefill
        self._agents = agents
        self._x, self._x1 = None, None

    def first_cache(self):
        cache, self._prefill = self._prefill, {}
        return cache

    def _row(self, x):
        if self._x is not x:
            self._x, self._x1 = x, x[None, :]
        return self._x1

    def _truth(self, e, copies, t, x, tol, cache):
        x1 = self._row(x)
        return e.guard.truth(lambda atom: _batch_violation(atom, t, x1, self.P1, cache, copies), tol)[0]

    def candidates(self, modes, t, x, tol, cache):
        # `_Run.fire` asks once, at the batch's state, modes and tolerance: the
        # agents with an enabled edge are the row's of the batch's evaluation
        # (the same violations, sliced into the prefill), in agent order
        return self._agents

    def enabled(self, i, mode, t, x, tol, cache):
        ag = self.sys.agents[i]
        for e in ag.automaton.outgoing[mode]:
            if self._truth(e, ag.automaton.copies, t, x, tol, cache)[ag.copy]:
                return e
        return None

    def reset(self, e, ag, t, x):
        x1 = self._row(x)
        out = e.reset(t, x1, self.P1, ag.copy) if ag.automaton.copies > 1 else e.reset(t, x1, self.P1)
        out = np.asarray(out, dtype=float)
        if out.shape != x1.shape:
            raise ValueError(f"reset of edge {e.name!r} (batched): returned shape {out.shape}, "
                             f"the batch of states has shape {x1.shape}")
        return out[0]


def _batch_violation(atom, t, X, P, cache, copies):
    """Violation ``g`` of an atom for a batch: shape ``(m, copies)``.

    The function's value is cached by function (a hysteresis pair shares
    it), the violation by atom (edges sharing an atom, sweeps after a jump);
    a 1-D level is per copy for a family and per run otherwise. Both are
    arrays over the runs, so a run's rows of a batch cache are its own cache.
    """
    gkey = ("g", id(atom))
    g = cache.get(gkey)
    if g is not None:
        return g
    key = id(atom.fn)
    val = cache.get(key)
    if val is None:
        val = cache[key] = np.asarray(atom.fn(t, X, P), dtype=float)
    m = X.shape[0]
    val = val.reshape(m, copies)
    lev = atom.level_value(P)
    if np.ndim(lev) == 1:
        if copies == 1:
            lev = np.reshape(lev, (m, 1))
        elif lev.shape[0] != copies:
            raise ValueError(f"level of atom {atom}: shape {lev.shape} for a family of {copies} "
                             "copies; a per-run level has shape (m, 1) or (m, copies), a per-copy "
                             "level (copies,)")
    g = cache[gkey] = val - lev if atom.sense == "below" else lev - val
    return g


class _Callbacks(ABC):
    """What a sampled batch evaluates over its active runs, at one sample.

    The batch loop (`_SampledBatch`) calls only these methods; the two
    strategies differ in how a callback meets the runs (all active runs in
    one call, or once per run). States ``X`` are ``(m, n_state)`` over the
    ``m`` active runs, modes ``M`` ``(m, n_agents)``, sides ``S`` ``(m,
    n_agents, n_slots)``, controls ``U`` as `control` returns them (None
    without a control).
    """

    def __init__(self, system):
        self.sys = system

    @abstractmethod
    def start(self, runs, index):
        """Take the active runs (`_SampledRun`, in row order) and their
        indices in the batch; called at the start and after every compaction."""

    @abstractmethod
    def edge_rows(self, t, X, M):
        """``(row, x, evaluator)`` of each active run that may take an edge at
        the sample ``t``, in row order: its state row and the guards' and
        resets' evaluator `_Run.fire` takes."""

    @abstractmethod
    def sigma(self, t, X, M, surface_tol):
        """Sides ``(m, n_agents, n_slots)`` held over the sampling interval:
        the signs of the surfaces of the current locations, 0 where a surface
        is within ``surface_tol`` of zero or unused."""

    @abstractmethod
    def control(self, t, X, M, S):
        """The held control of the active runs, or None without a control."""

    @abstractmethod
    def plant_fn(self, X, M, U, S):
        """``f(t, x) -> dx`` over the batch for one sampling interval (the
        held ``M``, ``U``, ``S``)."""

    @abstractmethod
    def step_fn(self, X, M, U):
        """``step(t, h, x) -> x(t + h)`` from the system's ``plant_step``, or None."""

    def interval(self, t, t_next, X, M, U, S, sem):
        """One sampling interval ``[t, t_next]`` of the plant with the held
        control: ``sem.substeps`` steps of ``plant_step``, or of `rk4_step` of
        `plant_fn`.

        Returns the new states and ``{row: (status, message)}`` of the runs
        whose integration failed (none with fixed steps).
        """
        step = self.step_fn(X, M, U)
        if step is None:
            f = self.plant_fn(X, M, U, S)

            def step(tt, h, x):
                return rk4_step(f, tt, h, x)
        h = (t_next - t) / sem.substeps
        x = X
        for s in range(sem.substeps):
            x = step(t + s * h, h, x)
            if x.shape != X.shape:
                raise ValueError(f"System plant_step: returned shape {x.shape}, the states have shape {X.shape}; "
                                 "a plant step returns the state at t + h")
        return x, {}


class _BatchedCallbacks(_Callbacks):
    """Evaluation over the active runs of a ``System(batched=True)``."""

    def __init__(self, system):
        super().__init__(system)
        self.P = None
        # per automaton, which surface slots each location has: the sides'
        # used mask of a sample is one lookup by the modes, not a pass over
        # the locations
        slots = max(1, system.n_slots)
        self._slots, base = [], 0
        for a in system.automata:
            table = np.zeros((len(a.locations), slots), dtype=bool)
            for li, loc in enumerate(a.locations):
                table[li, :len(loc.surfaces)] = True
            self._slots.append((a, base, table))
            base += a.copies

    def start(self, runs, index):
        self.P = BatchParams([r.p for r in runs], index)
        self._P1 = {}

    def edge_rows(self, t, X, M):
        # one guard evaluation for the batch at exact thresholds (tol 0, the
        # sampled rule); a run's evaluator starts from its rows of the values
        # and of the candidate agents
        cache = {}
        agents = self.candidates(t, X, M, 0.0, cache)
        for row in np.flatnonzero(agents.any(axis=1)):
            yield row, X[row], self.row_eval(int(row), cache, np.flatnonzero(agents[row]).tolist())

    def candidates(self, t, X, M, tol, cache):
        """Boolean ``(m, n_agents)``: the agents of each run with an enabled edge."""
        P = self.P
        mask = np.zeros(M.shape, dtype=bool)
        for a, base, _ in self._slots:
            Ma = M[:, base:base + a.copies]

            def violation(atom, copies=a.copies):
                return _batch_violation(atom, t, X, P, cache, copies)
            for li, edges in enumerate(a.outgoing):
                if not edges:
                    continue
                here = Ma == li
                if not here.any():
                    continue
                # the copies of this location for which some edge holds
                enabled = edges[0].guard.truth(violation, tol)
                for e in edges[1:]:
                    enabled = enabled | e.guard.truth(violation, tol)
                mask[:, base:base + a.copies] |= here & enabled
        return mask

    def row_eval(self, row, cache, agents):
        P1 = self._P1.get(row)
        if P1 is None:
            P1 = self._P1[row] = self.P.take([row])
        prefill = {key: val[row:row + 1] for key, val in cache.items()}
        return _RowEval(self.sys, P1, prefill, agents)

    def sigma(self, t, X, M, surface_tol):
        sys, P = self.sys, self.P
        m = X.shape[0]
        shape = (m, sys.n_agents, max(1, sys.n_slots))
        given = sys.surfaces is not None
        values = sys.checked_surfaces(t, X, P, M, shape) if given else np.zeros(shape)
        if len(self._slots) == 1:
            used = self._slots[0][2][M]
        else:
            used = np.concatenate([table[M[:, base:base + a.copies]] for a, base, table in self._slots], axis=1)
        if not given:
            for a, base, _ in self._slots:
                c = a.copies
                Ma = M[:, base:base + c]
                for li, loc in enumerate(a.locations):
                    if not loc.surfaces:
                        continue
                    here = Ma == li
                    if not here.any():
                        continue
                    for j, s in enumerate(loc.surfaces):
                        v = np.asarray(s(t, X, P), dtype=float).reshape(m, c)
                        values[:, base:base + c, j] = np.where(here, v, values[:, base:base + c, j])
        on = np.abs(values) <= surface_tol
        return np.where(used & ~on, np.sign(values), 0.0)

    def control(self, t, X, M, S):
        return self.sys.control(t, X, self.P, M, S) if self.sys.control is not None else None

    def plant_fn(self, X, M, U, S):
        """``f(t, x) -> dx`` over the batch for one sampling interval."""
        sys, P = self.sys, self.P
        if sys.control is not None:
            return lambda t, xx: np.asarray(sys.plant(t, xx, P, M, U), dtype=float)
        return lambda t, xx: np.asarray(sys.flow(t, xx, P, M, S), dtype=float)

    def step_fn(self, X, M, U):
        """``step(t, h, x) -> x(t + h)`` from the system's ``plant_step``, or None."""
        sys, P = self.sys, self.P
        if sys.plant_step is None:
            return None
        return lambda t, h, xx: np.asarray(sys.plant_step(t, h, xx, P, M, U), dtype=float)


class _PerRunCallbacks(_Callbacks):
    """Evaluation over the active runs of a system with single-run callbacks:
    each callback once per run, on the run's row of the batch and its dict."""

    def start(self, runs, index):
        self.runs = list(runs)
        self.evals = [_DictEval(self.sys, r.p) for r in self.runs]
        self._X, self._rows = None, None

    def edge_rows(self, t, X, M):
        # every run: a run's guards are evaluated by its own fire
        yield from zip(range(len(self.runs)), self.rows(X), self.evals)

    def rows(self, X):
        # the same row objects for every callback at one batch state, so that
        # models recognising a point by its array's identity share their work
        if self._X is not X:
            self._X, self._rows = X, list(X)
        return self._rows

    def sigma(self, t, X, M, surface_tol):
        sys = self.sys
        if not sys.n_slots:
            return np.zeros((X.shape[0], sys.n_agents, 1))
        out = None
        for b, (x, r) in enumerate(zip(self.rows(X), self.runs)):
            values, used = sys.surface_matrix(t, x, r.p, M[b])
            on = np.abs(values) <= surface_tol
            sg = np.where(used & ~on, np.sign(values), 0.0)
            if X.shape[0] == 1:
                return sg[None]
            if out is None:
                out = np.empty((X.shape[0],) + sg.shape)
            out[b] = sg
        return out

    def control(self, t, X, M, S):
        if not self.sys.has_control():
            return None
        return [self.sys.compute_control(t, x, r.p, M[b], S[b])
                for b, (x, r) in enumerate(zip(self.rows(X), self.runs))]

    def plant_fn(self, X, M, U, S):
        """``f(t, x) -> dx`` over the batch for one sampling interval (the
        held ``M``, ``U``, ``S``); at ``X`` itself the runs get the rows the
        control got."""
        compute = self.sys.compute_plant
        if X.shape[0] == 1:
            # a single run: no per-row loop, its derivative as a (1, n_state) view
            p, m0, u0, s0, first = self.runs[0].p, M[0], None if U is None else U[0], S[0], self.rows(X)[0]

            def one(t, xx):
                return compute(t, first if xx is X else xx[0], p, m0, u0, s0)[None]
            return one
        runs = self.runs

        def many(t, xx):
            out = np.empty_like(xx)
            for b, (x, r) in enumerate(zip(self.rows(xx), runs)):
                out[b] = compute(t, x, r.p, M[b], None if U is None else U[b], S[b])
            return out
        return many

    def step_fn(self, X, M, U):
        """``step(t, h, x) -> x(t + h)`` from the system's ``plant_step``, or None."""
        plant_step = self.sys.plant_step
        if plant_step is None:
            return None
        runs = self.runs
        if X.shape[0] == 1:
            # a single run: its step as a (1, n_state) view, no per-row loop
            p, m0, u0 = runs[0].p, M[0], None if U is None else U[0]
            return lambda t, h, xx: np.asarray(plant_step(t, h, xx[0], p, m0, u0), dtype=float)[None]

        def step(t, h, xx):
            out = np.empty_like(xx)
            for b, r in enumerate(runs):
                out[b] = plant_step(t, h, xx[b], r.p, M[b], None if U is None else U[b])
            return out
        return step

    def interval(self, t, t_next, X, M, U, S, sem):
        """One sampling interval: fixed steps (`_Callbacks.interval`) or, for
        an adaptive ``plant_method``, each run integrated alone with its own
        steps (the run's ``nfev`` counts them)."""
        if sem.plant_method == "rk4":
            return super().interval(t, t_next, X, M, U, S, sem)
        out = np.array(X)
        failed = {}
        compute = self.sys.compute_plant
        for row, r in enumerate(self.runs):
            def f(tt, x, row=row, r=r):
                r.nfev += 1
                return compute(tt, x, r.p, M[row], None if U is None else U[row], S[row])
            sol = integrate(f, (t, t_next), X[row], method=sem.plant_method, rtol=sem.rtol, atol=sem.atol)
            if sol.status == -1:
                failed[row] = ("solver_failed",
                               f"plant integration failed on [{float(t)!r}, {float(t_next)!r}]: {sol.message}")
            out[row] = sol.y[:, -1]
        return out, failed


class _SampledBatch:
    """Zero-order-hold simulation of a batch of runs, one sample at a time.

    Regular samples ``k = 0..n`` of every run are written into the buffers
    ``(B, n + 1, ...)``; a run that ends is compacted out of the active rows.
    """

    def __init__(self, system, runs, semantics, progress):
        self.sys, self.runs, self.sem = system, runs, semantics
        self.cb = _BatchedCallbacks(system) if system.batched else _PerRunCallbacks(system)
        r0 = runs[0]
        self.n = semantics.n_samples((r0.t0, r0.t1))
        B = len(runs)
        self.progress = _Progress(progress, self.n * B, "sample", r0.t0, r0.t1)
        self.wall = np.zeros(B)
        self.n_regular = np.full(B, self.n + 1)
        self.times = _sample_times(r0.t0, r0.t1, semantics.ts, self.n + 1)
        # samples integrated so far, and per run when it ended; with the
        # fixed-step plant every sample costs the same RHS evaluations
        self.steps = 0
        self.nstep = np.full(B, -1, dtype=np.int64)
        self.per_step = (int(system.has_control())
                         + (4 * semantics.substeps if semantics.plant_method == "rk4" else 0))
        self.start = _time.perf_counter()

    def run(self, X0):
        sys, sem, runs = self.sys, self.sem, self.runs
        B, n = len(runs), self.n
        # sample-major: each sample writes one contiguous block for the batch
        self.xs = np.empty((n + 1, B, X0.shape[1]))
        self.js = np.empty((n + 1, B), dtype=np.int64)
        self.ms = np.empty((n + 1, B, sys.n_agents), dtype=np.int64)
        self.active = np.arange(B)
        X = np.array(X0, dtype=float)
        M = np.array([r.modes for r in runs])
        J = np.zeros(B, dtype=np.int64)
        self.cb.start(runs, self.active)
        t0, t1 = runs[0].t0, runs[0].t1
        t = t0
        X, M, J = self._sample(0, t, X, M, J, "initial")
        has_control = sys.has_control()
        try:
            for kstep in range(n):
                if not self.active.size:
                    break
                t_next = min(t0 + (kstep + 1) * sem.ts, t1)
                S = self.cb.sigma(t, X, M, sem.surface_tol)
                U = self.cb.control(t, X, M, S) if has_control else None
                X, failed = self.cb.interval(t, t_next, X, M.copy(), U, S, sem)
                self.steps += 1
                t = t_next
                finite = np.isfinite(X)
                bad = () if finite.all() else np.flatnonzero(~finite.all(axis=1))
                for row in bad:
                    if row not in failed:
                        failed[row] = ("non_finite", "the state became non-finite between "
                                       f"t={float(t - sem.ts)!r} and t={float(t)!r}")
                if failed:
                    X, M, J = self._drop(failed, kstep + 1, X, M, J)
                    if not self.active.size:
                        break
                X, M, J = self._sample(kstep + 1, t, X, M, J, "sample")
                if kstep % PROGRESS_EVERY == 0:
                    self.progress.update((kstep + 1) * B, t)
            for b in self.active:
                runs[b].end("finished", f"reached t={runs[b].t1!r}")
                self.wall[b] = _time.perf_counter() - self.start
        finally:
            self.progress.close()

    def _drop(self, ended, n_regular, X, M, J):
        """End the runs at rows ``ended`` ({row: (status, message)}) with
        ``n_regular`` regular samples stored, and compact them out."""
        keep = np.ones(self.active.size, dtype=bool)
        for row, (status, message) in ended.items():
            b = self.active[row]
            self.runs[b].end(status, message)
            self.wall[b] = _time.perf_counter() - self.start
            self.n_regular[b] = n_regular
            self.nstep[b] = self.steps
            keep[row] = False
        self.active, X, M, J = self.active[keep], X[keep], M[keep], J[keep]
        if self.active.size:
            self.cb.start([self.runs[b] for b in self.active], self.active)
        return X, M, J

    def _sample(self, k, t, X, M, J, predicate):
        """Store regular sample ``k`` of the active runs, then take their
        urgent edges; runs whose jumps end them are compacted out."""
        active = self.active
        if active.size == len(self.runs):
            # no run has ended yet: plain slices, cheaper than an index array
            self.xs[k], self.js[k], self.ms[k] = X, J, M
        else:
            self.xs[k, active], self.js[k, active], self.ms[k, active] = X, J, M
        ended, resets = {}, {}
        for row, x, ev in self.cb.edge_rows(t, X, M):
            r = self.runs[active[row]]
            r.k = k
            try:
                xn, changed = r.fire(t, x, 0.0, predicate, ev)
            except _Stop as stop:
                ended[row] = (stop.status, stop.message)
                continue
            if changed:
                if xn is not x:
                    resets[row] = xn
                M[row] = r.modes
                J[row] = r.j
        if resets:
            # a new array: callbacks may have remembered the old one by identity
            X = X.copy()
            for row, xn in resets.items():
                X[row] = xn
        if ended:
            X, M, J = self._drop(ended, k + 1, X, M, J)
        return X, M, J

    def traces(self, reduce=None):
        """Per run, its `Trace` (or ``reduce(trace)``), in batch order."""
        out = []
        for b, r in enumerate(self.runs):
            nk = int(self.n_regular[b])
            x, j, m = self.xs[:nk, b], self.js[:nk, b], self.ms[:nk, b]
            t = self.times[:nk]
            if r.rec_t:
                t, j, x, m = _merge(r.after, (t, j, x, m), (r.rec_t, r.rec_j, r.rec_x, r.rec_m))
            else:
                t, x, j, m = t.copy(), x.copy(), j.copy(), m.copy()
            steps = self.steps if self.nstep[b] < 0 else int(self.nstep[b])
            r.nstep += steps
            r.nfev += steps * self.per_step
            tr = r.trace(t, j, x, m, float(self.wall[b]))
            out.append(tr if reduce is None else reduce(tr))
        return out


def _merge(after, regular, extra):
    """A run's regular samples with its extra samples, extra ``e`` right
    after regular sample ``after[e]`` (non-decreasing): the arrays
    ``np.insert(reg, np.asarray(after) + 1, ext, axis=0)`` gives, copied
    slice by slice between the extras (a single copy of the strided regular
    samples; ``np.insert`` takes about twice as long, issue 19).

    Parameters
    ----------
    after : list of int
    regular : tuple of ndarray
        Arrays of one length ``n`` (the regular samples, any strides).
    extra : tuple of sequence
        Per array of ``regular``, the ``len(after)`` extra entries.

    Returns
    -------
    list of ndarray
        Each of length ``n + len(after)``, in the dtype of its regular array.
    """
    out = []
    for reg, ext in zip(regular, extra):
        a = np.empty((len(reg) + len(after),) + reg.shape[1:], dtype=reg.dtype)
        prev = 0
        for e, k in enumerate(after):
            # regular samples prev..k land e places later, then extra e
            a[prev + e:k + 1 + e] = reg[prev:k + 1]
            a[k + 1 + e] = ext[e]
            prev = k + 1
        a[prev + len(after):] = reg[prev:]
        out.append(a)
    return out


def rk4_step(f, t, h, x):
    """One classical Runge-Kutta step of ``x' = f(t, x)`` over ``[t, t + h]``.

    The definition of the sampled plant step (``Sampled(plant_method='rk4')``):
    a system's ``plant_step`` must give these values bit for bit.

    Parameters
    ----------
    f : callable
        ``f(t, x) -> dx``, same shape as ``x``.
    t, h : float
        Start and length of the step [s].
    x : ndarray

    Returns
    -------
    ndarray
        The state at ``t + h``.
    """
    k1 = f(t, x)
    if k1.shape != x.shape:
        raise ValueError(f"plant/flow: returned shape {k1.shape}, the states have shape {x.shape}")
    k2 = f(t + h / 2, x + h / 2 * k1)
    k3 = f(t + h / 2, x + h / 2 * k2)
    k4 = f(t + h, x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _sample_times(t0, t1, ts, count):
    """The first ``count`` sample times ``min(t0 + k ts, t1)``, computed as
    the loop computes them (bit for bit)."""
    return np.array([t0] + [min(t0 + k * ts, t1) for k in range(1, count)], dtype=float)


def run_sampled(system, X0, modes0, t_span, params, semantics, progress, reduce=None):
    """Run a batch of sampled-data simulations; return one `Trace` per run
    (or ``reduce(trace)``), in batch order.

    Parameters
    ----------
    X0 : ndarray, shape (B, n_state)
    modes0 : list of B lists of location indices
    params : list of B dicts
    """
    runs = [_SampledRun(system, p, semantics, t_span, m) for p, m in zip(params, modes0)]
    batch = _SampledBatch(system, runs, semantics, progress)
    batch.run(X0)
    return batch.traces(reduce)
