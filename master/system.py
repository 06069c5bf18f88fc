"""A system: components and the connections between them, validated as a whole.

Every problem of a configuration is collected into one :class:`ConfigurationError`: unknown
components and variables, wrong causality, types a connection cannot carry, an input fed twice,
an input left unconnected (unless it has a start value), and algebraic loops between
feedthrough components. The evaluation orders are computed here, before the first step.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence

from master.component import CARRIED_TYPES, Component
from master.connection import Connection, Endpoint
from master.errors import ConfigurationError
from master.transform import NamedMapping


def _expand(component: Component, variable: str, ports: dict) -> list[str] | None:
    """Port names an endpoint stands for: itself, or every element ``variable[i]``."""
    if variable in ports:
        return [variable]
    elements, i = [], 1
    while f"{variable}[{i}]" in ports:
        elements.append(f"{variable}[{i}]")
        i += 1
    return elements or None


def _hint(name: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


class System:
    """Components plus connections, resolved to scalar :class:`Connection` objects.

    Parameters
    ----------
    components : sequence of Component
        Participants, with unique names; their order is the declaration order.
    connections : iterable of (source, target) or (source, target, transform)
        Each side ``"component.variable"`` or a list of them; a variable that names an array
        stands for all of its elements ``name[1..n]``. Sides of equal length pair element by
        element; a single source fans out to every target. ``transform`` (a
        :class:`~master.transform.Linear`, :class:`~master.transform.Mapping` or
        :class:`~master.transform.NamedMapping`, or any function of the value) applies to
        each element; the first three are checked against the ends' types.

    Raises
    ------
    ConfigurationError
        Listing every problem found.
    """

    def __init__(self, components: Sequence[Component],
                 connections: Iterable[tuple] = ()):
        self.components: dict[str, Component] = {}
        problems: list[str] = []
        for c in components:
            if c.name in self.components:
                problems.append(f"component name {c.name!r} is used twice")
            elif "." in c.name or not c.name:
                problems.append(f"component name {c.name!r} is invalid; expected a non-empty "
                                "name without '.'")
            self.components[c.name] = c
        self.connections: list[Connection] = []
        for source, target, *transform in connections:
            problems += self._resolve(source, target, *transform)
        problems += self._check_inputs()
        self.feedthrough_order: list[str] = []
        if not problems:
            problems += self._order_feedthrough()
        if problems:
            raise ConfigurationError(problems)
        self.dependency_order = self._dependency_order()

    def _side(self, spec: str | list[str], kind: str, label: str, problems: list[str]):
        """Expand one side of a connection to [(component, port, Port)], arrays included."""
        out = []
        for text in spec if isinstance(spec, list) else [spec]:
            try:
                end = Endpoint.parse(text)
            except ValueError as e:
                problems.append(str(e))
                continue
            comp = self.components.get(end.component)
            if comp is None:
                problems.append(f"connection {label}: unknown component "
                                f"{end.component!r}{_hint(end.component, self.components)}; "
                                f"expected one of {sorted(self.components)}")
                continue
            ports = getattr(comp, kind)
            names = _expand(comp, end.variable, ports)
            if names is None:
                other = comp.inputs if kind == "outputs" else comp.outputs
                if _expand(comp, end.variable, other) is not None:
                    why = (f"is an {'input' if kind == 'outputs' else 'output'}, "
                           f"expected an {kind[:-1]}")
                elif _expand(comp, end.variable, {**getattr(comp, "parameters", {}),
                                                  **getattr(comp, "locals", {})}) is not None:
                    why = f"is not an {kind[:-1]} (a connection joins an output to an input)"
                else:
                    why = (f"does not exist{_hint(end.variable, ports)}; its {kind} are "
                           f"{sorted(ports)}")
                problems.append(f"connection {label}: variable {end.variable!r} of component "
                                f"{end.component!r} {why}")
                continue
            out += [(end.component, n, ports[n]) for n in names]
        return out

    def _resolve(self, source: str | list[str], target: str | list[str],
                 transform=None) -> list[str]:
        label = f"{source} -> {target}"
        problems: list[str] = []
        srcs = self._side(source, "outputs", label, problems)
        dsts = self._side(target, "inputs", label, problems)
        if problems:
            return problems
        if len(srcs) == 1 and len(dsts) > 1:
            srcs = srcs * len(dsts)
        if len(srcs) != len(dsts):
            return [f"connection {label} joins {len(srcs)} elements to {len(dsts)}; expected "
                    "the same number"]
        for (sc, s, sp), (dc, d, dp) in zip(srcs, dsts):
            st, dt = sp.type, dp.type
            conn = Connection(Endpoint(sc, s), Endpoint(dc, d))
            kinds = getattr(transform, "kinds", None)
            if kinds is not None and (st not in kinds or dt not in kinds):
                problems.append(f"connection {conn} joins an output of type {st} to an input "
                                f"of type {dt}; its {type(transform).__name__} transformation "
                                f"applies to {' and '.join(kinds)} variables")
                continue
            if isinstance(transform, NamedMapping):
                try:
                    fn = transform.resolved(self.components[sc], s, self.components[dc], d,
                                            f"connection {conn}")
                except ConfigurationError as e:
                    problems += e.problems
                    continue
                conn = Connection(conn.source, conn.target, fn)
            elif transform is not None:
                conn = Connection(conn.source, conn.target, transform)
            if st not in CARRIED_TYPES or dt not in CARRIED_TYPES:
                bad, bt = (s, st) if st not in CARRIED_TYPES else (d, dt)
                problems.append(f"connection {conn}: variable {bad!r} is of type {bt}, which a "
                                f"connection cannot carry (expected one of "
                                f"{', '.join(CARRIED_TYPES)})")
            elif st != dt and not (st == "integer" and dt == "real"):
                problems.append(f"connection {conn} joins an output of type {st} to an input "
                                f"of type {dt}")
            else:
                self.connections.append(conn)
        return problems

    def _check_inputs(self) -> list[str]:
        problems, fed, variable = [], {}, {}
        for conn in self.connections:
            comp = self.components[conn.target.component]
            key = (conn.target.component, comp.alias_key(conn.target.variable))
            if conn.target in fed:
                problems.append(f"input {conn.target} is fed twice: from {fed[conn.target]} and "
                                f"from {conn.source}")
            elif key in variable:
                problems.append(f"inputs {variable[key]} and {conn.target} are aliases of one "
                                f"variable; connect only one (fed from {fed[variable[key]]} "
                                f"and {conn.source})")
            else:
                fed[conn.target] = conn.source
                variable[key] = conn.target
        for comp in self.components.values():
            # an input is set when it or an alias of it is fed, has a start value or is
            # given one (FMI 1.0 aliases carry no start of their own)
            given = [n for n, p in comp.inputs.items() if p.has_start]
            given += [n for n in getattr(comp, "start_values", {}) if n in comp.inputs]
            settled = {comp.alias_key(n) for n in given} | {
                k for c, k in variable if c == comp.name}
            for name in comp.inputs:
                if comp.alias_key(name) not in settled:
                    problems.append(f"input {comp.name}.{name} is not connected and has no "
                                    "start value")
        return problems

    def _edges(self, only_feedthrough: bool) -> dict[str, set[str]]:
        edges: dict[str, set[str]] = {n: set() for n in self.components}
        for conn in self.connections:
            s, t = conn.source.component, conn.target.component
            if only_feedthrough and not (self.components[s].feedthrough
                                         and self.components[t].feedthrough):
                continue
            if s != t:
                edges[s].add(t)
        return edges

    def _order_feedthrough(self) -> list[str]:
        """Topological order of feedthrough components (Kahn); a cycle is an algebraic loop."""
        edges = self._edges(only_feedthrough=True)
        ft = [n for n, c in self.components.items() if c.feedthrough]
        selfloops = sorted({c.source.component for c in self.connections
                            if c.source.component == c.target.component
                            and self.components[c.source.component].feedthrough})
        if selfloops:
            return [f"algebraic loop: feedthrough component {n!r} feeds its own input; break "
                    "it with a component that is not feedthrough" for n in selfloops]
        indegree = {n: 0 for n in ft}
        for n in ft:
            for m in edges[n]:
                indegree[m] += 1
        ready = [n for n in ft if indegree[n] == 0]
        order = []
        while ready:
            n = ready.pop(0)
            order.append(n)
            for m in sorted(edges[n], key=ft.index):
                indegree[m] -= 1
                if indegree[m] == 0:
                    ready.append(m)
        if len(order) < len(ft):
            loop = [n for n in ft if n not in order]
            return [f"algebraic loop between feedthrough components {loop}; break it with a "
                    "component that is not feedthrough"]
        self.feedthrough_order = order
        return []

    def _dependency_order(self) -> list[str]:
        """Gauss-Seidel order: strongly connected components in topological order (Tarjan),
        declaration order inside each loop and between independent ones."""
        edges = self._edges(only_feedthrough=False)
        names = list(self.components)
        index: dict[str, int] = {}
        low: dict[str, int] = {}
        stack: list[str] = []
        on_stack: set[str] = set()
        sccs: list[list[str]] = []

        def visit(v: str) -> None:
            index[v] = low[v] = len(index)
            stack.append(v)
            on_stack.add(v)
            for w in sorted(edges[v], key=names.index):
                if w not in index:
                    visit(w)
                    low[v] = min(low[v], low[w])
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
            if low[v] == index[v]:
                scc = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    scc.append(w)
                    if w == v:
                        break
                sccs.append(sorted(scc, key=names.index))

        for v in names:
            if v not in index:
                visit(v)
        return [n for scc in reversed(sccs) for n in scc]

    def inputs_of(self, component: str) -> list[Connection]:
        """Connections feeding ``component``."""
        return [c for c in self.connections if c.target.component == component]
