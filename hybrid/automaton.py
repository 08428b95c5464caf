"""Declaration of hybrid automata: locations, edges, automata and systems.

An `Automaton` is a set of locations (modes) with flows and a set of edges
with guards, resets and priorities. A `System` puts several automata (one per
agent, or a *family* of identical agents) over one shared continuous state.

Rules of the extension contract (what the engine assumes of callbacks):

1. ``flow(t, x, p[, sigma])`` returns ``dx/dt`` as an array of the state's
   shape. With several agents and no system-level flow, the contributions
   of all agents' current locations are **added** (each agent writes its own
   components, the rest are zero).
2. With discontinuity surfaces ``s_j(t, x, p)``, the flow (or control law)
   takes ``sigma``: ``+1``/``-1`` for the side of each surface, the
   equivalent value in ``(-1, 1)`` while sliding (Filippov). The flow must be
   affine in ``sigma`` on the surface for the equivalent dynamics to be exact.
3. ``control(t, x, p[, sigma]) -> u`` with ``flow(t, x, p, u)`` splits a
   location into a control law and a plant: continuous semantics evaluates
   both at every instant, sampled semantics holds ``u`` between samples.
4. ``reset(t, x, p) -> x+`` (``reset(t, x, p, k)`` for copy ``k`` of a family).
5. Callbacks never modify ``x`` or ``p`` in place.
6. States may be recognised by array identity: at one evaluation point the
   engine hands every callback the same array, and it never writes into an
   array it has handed out (a new state is a new array), so a callback may
   remember work for ``(t, x)`` by ``x is x_prev and t == t_prev``
   (:class:`hybrid.Memo`). An equal state in another array (the Filippov
   rates probe copies) is recognised only by value. docs/design.md §4.
7. A location's flow and surfaces are defined, and continuous, a little
   beyond its exit guards: continuous time evaluates them there (the stages
   of the solver step that crosses a guard, and the event location inside
   that step interpolates them), so a flow that jumps at its own exit guard
   makes the state at the event inaccurate. Where a flow is continuous but
   not smooth, the location declares the set as ``kinks``: a solver step
   across a kink keeps an error its estimate does not see (an explicit
   Runge-Kutta step assumes a smooth flow). docs/design.md §2.
8. Where the flow changes on a time scale that the state can make
   arbitrarily short (a singularity it approaches, such as a bearing to a
   point that passes close by), the location declares that scale as
   ``time_scale``: an explicit Runge-Kutta step much longer than the time
   over which the flow changes by O(1) samples too few stages of that change
   for its error estimate to see the error, so continuous time bounds every
   step by a fraction of the declared scale (``hybrid/engine.py``, Time
   scales). The scale must fall no faster than time passes along the motion
   (a distance to the singularity over a speed bound, not the inverse of the
   current rate of change, which can be long one step before the change), so
   that a step of a fraction of it cannot reach the change.
"""

import numbers
from dataclasses import dataclass

import numpy as np

from .guards import Guard

__all__ = ["Location", "Edge", "Automaton", "System", "Agent", "Occupied", "Occupancy", "DeclarationError"]


class DeclarationError(ValueError):
    """An automaton or system declaration that cannot be simulated."""


def _integer(value, what):
    """``value`` as an int, refusing floats with a fraction, bools and text."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if not (isinstance(value, numbers.Real) and float(value).is_integer()):
            raise DeclarationError(f"{what}: {value!r} must be an integer")
    return int(value)


class Location:
    """A mode of an automaton.

    Parameters
    ----------
    name : str
        Unique within the automaton.
    flow : callable, optional
        ``flow(t, x, p)`` or, with surfaces, ``flow(t, x, p, sigma)``; with a
        ``control``, the plant ``flow(t, x, p, u)``. May be omitted when the
        `System` gives a vectorized flow.
    control : callable, optional
        ``control(t, x, p)`` or ``control(t, x, p, sigma)`` returning ``u``.
    surfaces : sequence of callables, optional
        Discontinuity surfaces ``s_j(t, x, p)`` of the ``sign()`` terms.
    surface_names : sequence of str, optional
        Names of the surfaces for the trace (default ``s0, s1, ...``).
    kinks : callable, optional
        ``kinks(t, x, p)`` returning an array of shape ``(m,)`` (``(copies,
        m)`` for a family): functions whose zero sets are where the flow of
        this location is continuous but not smooth (a ``min``, a clipped
        weight). Continuous time stops where one changes sign, with no
        discrete change, so that no solver step spans a kink (rule 7).
    time_scale : callable, optional
        ``time_scale(t, x, p)`` returning a time [s] (shape ``(copies,)`` for
        a family; ``inf`` where no scale applies) over which the flow of this
        location may change by O(1): its value and its rates bounded by those
        of a function varying on that time. Continuous time bounds every
        solver step by a fraction of it (rule 8).
    """

    def __init__(self, name, flow=None, control=None, surfaces=(), surface_names=None, kinks=None,
                 time_scale=None):
        if not isinstance(name, str) or not name:
            raise DeclarationError(f"Location name: {name!r} must be a non-empty string")
        self.name = name
        self.flow = flow
        self.control = control
        self.surfaces = list(surfaces)
        if surface_names is None:
            surface_names = [f"s{j}" for j in range(len(self.surfaces))]
        if len(surface_names) != len(self.surfaces):
            raise DeclarationError(
                f"Location {name!r} surface_names: {len(surface_names)} names for "
                f"{len(self.surfaces)} surfaces; they must match")
        self.surface_names = list(surface_names)
        if kinks is not None and not callable(kinks):
            raise DeclarationError(f"Location {name!r} kinks: {kinks!r} must be callable kinks(t, x, p)")
        self.kinks = kinks
        if time_scale is not None and not callable(time_scale):
            raise DeclarationError(
                f"Location {name!r} time_scale: {time_scale!r} must be callable time_scale(t, x, p)")
        self.time_scale = time_scale
        if control is not None and flow is None:
            raise DeclarationError(f"Location {name!r}: a control law needs a plant flow(t, x, p, u)")

    def __repr__(self):
        return f"Location({self.name!r})"


class Edge:
    """A discrete transition.

    Parameters
    ----------
    source, target : str
        Location names.
    guard : Guard
        Built from `below` / `above` atoms; the edge is urgent: it fires as
        soon as the guard holds.
    reset : callable, optional
        ``reset(t, x, p) -> x+``; identity when omitted.
    priority : int, optional
        Among enabled edges of one agent, the highest priority fires first;
        ties go to declaration order.
    name : str, optional
        Defaults to ``"source->target"``.
    """

    def __init__(self, source, target, guard, reset=None, priority=0, name=None):
        if not isinstance(guard, Guard):
            raise DeclarationError(
                f"Edge {source!r}->{target!r} guard: {guard!r} is not a Guard (use below/above)")
        self.source = source
        self.target = target
        self.guard = guard
        self.reset = reset
        self.priority = _integer(priority, f"Edge {source!r}->{target!r} priority")
        if reset is not None and not callable(reset):
            raise DeclarationError(f"Edge {source!r}->{target!r} reset: {reset!r} is not callable")
        self.name = name or f"{source}->{target}"

    def __repr__(self):
        return f"Edge({self.name!r}: {self.source!r} -> {self.target!r})"


class Automaton:
    """A hybrid automaton, or a family of identical ones.

    Parameters
    ----------
    name : str
    locations : sequence of Location
    edges : sequence of Edge
    copies : int, optional
        Number of agents sharing this declaration. With ``copies > 1`` every
        atom and surface function returns an array of shape ``(copies,)`` and
        the `System` must give the flow.

    Attributes
    ----------
    graph : networkx.MultiDiGraph
        Locations as nodes, edges as edges keyed by edge name, with the guard
        text as ``label`` and the `Edge` object as ``edge``.
    """

    def __init__(self, name, locations, edges=(), copies=1):
        self.name = name
        self.locations = list(locations)
        self.edges = list(edges)
        self.copies = _integer(copies, f"Automaton {name!r} copies")
        if self.copies < 1:
            raise DeclarationError(f"Automaton {name!r} copies: {copies!r} must be >= 1")
        names = [loc.name for loc in self.locations]
        if not names:
            raise DeclarationError(f"Automaton {name!r} locations: at least one location is needed")
        if len(set(names)) != len(names):
            raise DeclarationError(f"Automaton {name!r} locations: duplicate names in {names}")
        self.location_names = names
        self._index = {n: i for i, n in enumerate(names)}
        seen = set()
        for e in self.edges:
            for end in (e.source, e.target):
                if end not in self._index:
                    raise DeclarationError(
                        f"Automaton {name!r} edge {e.name!r}: location {end!r} is not one of {names}")
            if e.name in seen:
                raise DeclarationError(f"Automaton {name!r} edges: duplicate edge name {e.name!r}")
            seen.add(e.name)
        # Outgoing edges per location, highest priority first, then declaration order.
        self.outgoing = [
            sorted((e for e in self.edges if e.source == n), key=lambda e: -e.priority)
            for n in names
        ]
        self.n_surfaces = max(len(loc.surfaces) for loc in self.locations)
        self.graph = self._build_graph()

    def index(self, location):
        """Index of a location name."""
        try:
            return self._index[location]
        except KeyError:
            raise DeclarationError(
                f"Automaton {self.name!r}: location {location!r} is not one of {self.location_names}"
            ) from None

    def _build_graph(self):
        import networkx as nx   # loaded where a graph is asked for (start-up time)

        g = nx.MultiDiGraph(name=self.name)
        for loc in self.locations:
            g.add_node(loc.name, location=loc, surfaces=list(loc.surface_names))
        for e in self.edges:
            g.add_edge(e.source, e.target, key=e.name, label=str(e.guard),
                       priority=e.priority, reset=e.reset is not None, edge=e)
        return g

    def __repr__(self):
        return f"Automaton({self.name!r}, locations={self.location_names}, copies={self.copies})"


@dataclass(frozen=True, eq=False)
class Occupied:
    """A location occupied by at least one copy of an automaton.

    Attributes
    ----------
    automaton : Automaton
    base : int
        System index of the automaton's first agent.
    location : int
        Location index.
    copies : ndarray of int
        Copy indices in that location.
    mask : ndarray of bool, shape (automaton.copies,)
        True for those copies.
    agents : ndarray of int
        Their system agent indices (``base + copies``).
    """

    automaton: "Automaton"
    base: int
    location: int
    copies: np.ndarray
    mask: np.ndarray
    agents: np.ndarray


@dataclass(frozen=True, eq=False)
class Occupancy:
    """Occupied locations of a mode vector and the used surface slots
    (bool ``(n_agents, n_slots)``)."""

    locations: list
    used: np.ndarray


@dataclass(frozen=True)
class Agent:
    """One agent of a `System`: copy ``copy`` of ``automaton``.

    Attributes
    ----------
    label : str
        ``automaton.name``, or ``name[k]`` for copy ``k`` of a family.
    automaton : Automaton
    copy : int
        Index of the agent within its family (0 for a single automaton).
    base : int
        Index in the system of the family's first agent.
    """

    label: str
    automaton: "Automaton"
    copy: int
    base: int


def pick(value, k):
    """Entry ``k`` of a per-copy value as a float (a scalar is every copy's)."""
    if isinstance(value, np.ndarray):
        if value.ndim == 1:
            return float(value[k])
        return float(value.flat[k]) if value.ndim else float(value)
    return float(np.ravel(value)[k]) if np.ndim(value) else float(value)


class System:
    """Several automata over one shared continuous state vector.

    Parameters
    ----------
    automata : Automaton or sequence of Automaton
        Agents are the automata's copies in order; agent labels are the
        automaton name, or ``name[k]`` for copy ``k`` of a family.
    flow : callable, optional
        Vectorized ``flow(t, x, p, modes, sigma) -> dx`` where ``modes`` is an
        int array ``(n_agents,)`` of location indices and ``sigma`` a float
        array ``(n_agents, n_slots)`` (surface sides of each agent's current
        location, unused slots 0).
    control, plant : callable, optional
        Vectorized split: ``control(t, x, p, modes, sigma) -> u`` and
        ``plant(t, x, p, modes, u) -> dx``.
    plant_step : callable, optional
        ``plant_step(t, h, x, p, modes, u) -> x(t + h)``: one classical RK4
        step of ``plant`` with ``u`` held, in one call (a compiled kernel,
        say). Sampled semantics with ``plant_method='rk4'`` use it instead
        of four ``plant`` calls; it must equal :func:`hybrid.rk4_step`
        of ``plant`` bit for bit (the model's tests hold the two together).
        Needs ``control`` and ``plant``.
    surfaces : callable, optional
        ``surfaces(t, x, p, modes) -> (n_agents, n_slots)``: the values
        of every agent's current-location surfaces in one call (batched
        systems: ``(m, n_agents, n_slots)``); slots an agent's location does
        not have are ignored. The engine uses it wherever it needs all
        surfaces at one state (the sides of a sample, the surfaces after an
        event, and the Filippov rates of a sliding set whose surfaces
        belong to several locations' functions: one call per probe point);
        it must equal the locations' own surface functions bit for bit.
    breaks : callable, optional
        ``breaks(p) -> times``: the instants [s], sorted, at which the
        dynamics are discontinuous in time (an input held over intervals
        changes its value). Continuous semantics never step over one: the
        solver stops and restarts there, so each step integrates a flow
        that is smooth in time (an error controller does not see a jump
        inside a step). Sampled semantics hold inputs per sample instead.
    batched : bool, optional
        The callbacks (system flow or control/plant, atoms, surfaces,
        resets) take a batch of runs at once: ``x`` of shape
        ``(m, n_state)``, ``modes (m, n_agents)``, ``sigma (m, n_agents,
        n_slots)`` and ``p`` a `BatchParams` (see `simulate_batch`). Sampled
        semantics only; needs a system-level ``flow`` or ``control``+``plant``.
    """

    def __init__(self, automata, flow=None, control=None, plant=None, batched=False, plant_step=None,
                 surfaces=None, breaks=None):
        if isinstance(automata, Automaton):
            automata = [automata]
        self.automata = list(automata)
        if not self.automata:
            raise DeclarationError("System automata: at least one automaton is needed")
        if (control is None) != (plant is None):
            raise DeclarationError("System control/plant: give both or neither")
        if flow is not None and control is not None:
            raise DeclarationError("System: give either flow or control+plant, not both")
        for a in self.automata:
            if not isinstance(a, Automaton):
                raise DeclarationError(f"System automata: {a!r} is not an Automaton")
        if plant_step is not None and plant is None:
            raise DeclarationError("System plant_step: a step of the plant needs control and plant")
        for what, fn in (("flow", flow), ("control", control), ("plant", plant), ("plant_step", plant_step),
                         ("surfaces", surfaces), ("breaks", breaks)):
            if fn is not None and not callable(fn):
                raise DeclarationError(f"System {what}: {fn!r} is not callable")
        self.flow, self.control, self.plant, self.plant_step = flow, control, plant, plant_step
        self.surfaces = surfaces
        self.breaks = breaks
        self.batched = bool(batched)
        self.agents = []
        base = 0
        for a in self.automata:
            for k in range(a.copies):
                self.agents.append(Agent(a.name if a.copies == 1 else f"{a.name}[{k}]", a, k, base))
            base += a.copies
        self.n_agents = len(self.agents)
        labels = [ag.label for ag in self.agents]
        if len(set(labels)) != len(labels):
            raise DeclarationError(f"System: agent labels must be unique, got {labels}")
        self.n_slots = max(a.n_surfaces for a in self.automata)
        self._occupancy = (None, None)
        self.vectorized = flow is not None or control is not None
        if self.batched and not self.vectorized:
            raise DeclarationError("System batched=True: give a system-level flow or control+plant "
                                   "(location flows are single-run callbacks)")
        if not self.vectorized:
            for a in self.automata:
                if a.copies > 1:
                    raise DeclarationError(
                        f"System: automaton {a.name!r} is a family (copies={a.copies}); "
                        "give the System a vectorized flow or control+plant")
                for loc in a.locations:
                    if loc.flow is None:
                        raise DeclarationError(
                            f"System: location {loc.name!r} of {a.name!r} has no flow and "
                            "the System gives none")

    @property
    def labels(self):
        """Agent labels in order."""
        return [ag.label for ag in self.agents]

    def has_control(self):
        """True when the dynamics are split into a control law and a plant."""
        if self.vectorized:
            return self.control is not None
        return any(loc.control is not None for a in self.automata for loc in a.locations)

    # -- evaluation helpers used by the engines ---------------------------------

    def location(self, agent, mode):
        """The `Location` object of ``agent`` in location index ``mode``."""
        return self.agents[agent].automaton.locations[mode]

    def compute_control(self, t, x, p, modes, sigma):
        """Control values ``u`` (vectorized) or a list of per-agent ``u``."""
        if self.vectorized:
            return self.control(t, x, p, modes, sigma) if self.control else None
        us = []
        for i, ag in enumerate(self.agents):
            loc = ag.automaton.locations[modes[i]]
            if loc.control is None:
                us.append(None)
            elif loc.surfaces:
                us.append(loc.control(t, x, p, sigma[i, :len(loc.surfaces)]))
            else:
                us.append(loc.control(t, x, p))
        return us

    def compute_plant(self, t, x, p, modes, u, sigma):
        """``dx/dt`` for a held control ``u`` (and held ``sigma`` for plain flows)."""
        if self.vectorized:
            if self.control is not None:
                return np.asarray(self.plant(t, x, p, modes, u), dtype=float)
            return np.asarray(self.flow(t, x, p, modes, sigma), dtype=float)
        dx = np.zeros_like(x, dtype=float)
        for i, ag in enumerate(self.agents):
            loc = ag.automaton.locations[modes[i]]
            if loc.control is not None:
                dx = dx + np.asarray(loc.flow(t, x, p, u[i]), dtype=float)
            elif loc.surfaces:
                dx = dx + np.asarray(loc.flow(t, x, p, sigma[i, :len(loc.surfaces)]), dtype=float)
            else:
                dx = dx + np.asarray(loc.flow(t, x, p), dtype=float)
        return dx

    def rhs(self, t, x, p, modes, sigma):
        """Continuous-time right-hand side: control and plant at the same instant."""
        if self.vectorized and self.flow is not None:
            return np.asarray(self.flow(t, x, p, modes, sigma), dtype=float)
        return self.compute_plant(t, x, p, modes, self.compute_control(t, x, p, modes, sigma), sigma)

    def surface_matrix(self, t, x, p, modes):
        """Surface values of every agent's current location.

        Each surface function of a family is evaluated once (vectorized over
        its copies), not once per agent.

        Returns
        -------
        values : ndarray, shape (n_agents, n_slots)
        used : ndarray of bool, same shape
            False for slots the agent's location does not have (shared
            between calls with the same modes: read only).
        """
        occupied = self.occupancy(modes)
        if self.surfaces is not None:
            return self.checked_surfaces(t, x, p, modes, occupied.used.shape), occupied.used
        values = np.zeros((self.n_agents, max(1, self.n_slots)))
        for occ in occupied.locations:
            for j, s in enumerate(occ.automaton.locations[occ.location].surfaces):
                v = np.ravel(s(t, x, p))
                values[occ.agents, j] = v[occ.copies] if v.size > 1 else v[0]
        return values, occupied.used

    def checked_surfaces(self, t, x, p, modes, shape):
        """The values of the ``surfaces`` callback, refused by name when not of ``shape``."""
        values = np.asarray(self.surfaces(t, x, p, modes), dtype=float)
        if values.shape != shape:
            raise DeclarationError(f"System surfaces: returned shape {values.shape}, the sides have shape "
                                   f"{shape}; surfaces returns one value per agent and surface slot")
        return values

    def occupancy(self, modes):
        """The occupied locations for a mode vector (an `Occupancy`), cached
        while the modes do not change, which is most samples of a run."""
        key = np.asarray(modes).tobytes()
        if self._occupancy[0] == key:
            return self._occupancy[1]
        out = []
        base = 0
        for a in self.automata:
            m = np.asarray(modes[base:base + a.copies])
            for li in range(len(a.locations)):
                mask = m == li
                if mask.any():
                    copies = np.flatnonzero(mask)
                    out.append(Occupied(a, base, li, copies, mask, base + copies))
            base += a.copies
        used = np.zeros((self.n_agents, max(1, self.n_slots)), dtype=bool)
        for occ in out:
            used[occ.agents, :len(occ.automaton.locations[occ.location].surfaces)] = True
        used.flags.writeable = False
        occupied = Occupancy(out, used)
        self._occupancy = (key, occupied)
        return occupied

    def surface_values(self, t, x, p, agent, mode):
        """Values of the surfaces of ``agent``'s location ``mode`` (array)."""
        ag = self.agents[agent]
        loc = ag.automaton.locations[mode]
        return np.array([pick(s(t, x, p), ag.copy) for s in loc.surfaces], dtype=float)

    def __repr__(self):
        return f"System({[a.name for a in self.automata]}, n_agents={self.n_agents})"
