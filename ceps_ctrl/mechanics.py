"""Mechanisms assembled from bodies and elements with named flanges (after Modelica.Mechanics).

A *body* is one mechanical degree of freedom: a rotating inertia (angle ``theta_<key>``
[rad], speed ``omega_<key>`` [rad/s], inertia [kg m^2]) or a sliding mass (``x_<key>``
[m], ``v_<key>`` [m/s], mass [kg]). An *element* is a component with named ports, each
attached to a body's flange: it reads the flange positions and speeds, its own
states and the model inputs, and returns the generalized force it applies at each
port [N m or N], the rates of its states and its outputs. Every component equation
is written once, in its element; an :class:`Assembly` only sums forces::

    J_i q_i'' = sum over elements e attached to body i of f_e,i          (free body)
    q_i' = u_i  (input ``omega_<key>``)                                  (speed imposed: a dynamometer)
    q_i = 0                                                              (fixed)

**Rigid groups.** A design model makes stiff couplings rigid: bodies joined by
two-port elements into a group move as one, ``q_i = r_i Q``, with the ratios
``r_b = rho_e r_a`` of the joining elements (:meth:`Element.ratio`, ``v_b / v_a`` at
zero deflection) and ``Q`` the coordinate of the group's first body, whose state
names the group keeps. By virtual work the group obeys::

    (sum_i J_i r_i^2) Q'' = sum_i r_i E_i + sum_e Q_e

with ``E_i`` the forces of the elements that are not inside the group and ``Q_e``
the generalized force of each joining element, which is what its friction leaves
after the constraint force cancels (``Q_e = r_a f_e,a + r_b f_e,b``). A joining
element's friction depends on the force it transmits (a mesh: the normal load). That
constraint force follows from cutting the group's tree at the element: the bodies
``S`` on the side of port ``a`` need ``r_a f_e,a = sum_{i in S} r_i (J_i r_i Q'' - E_i)
- sum_{e' inside S} Q_e'``. It is evaluated with the frictionless ``Q''`` (one
fixed-point iteration), so the friction is exact to first order in the friction
coefficient: its relative error is of the order of ``mu``. Each element's
:meth:`Element.rigid` gives its forces for a transmitted force.

Contacts: an element owning LuGre friction declares each contact once
(:class:`Contact`: key, meaning, parameter path); the assembly collects them, so
state scales, regimes and reports are derived from one list.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ceps_ctrl import lugre
from ceps_ctrl.model import Model, Signal, Vars

MOTIONS = ("free", "speed", "fixed")


@dataclass(frozen=True)
class Flange:
    """Position ``q`` [rad or m] and speed ``v`` [rad/s or m/s] at a port."""

    q: Any
    v: Any


GROUND = Flange(0.0, 0.0)


@dataclass(frozen=True)
class Body:
    """One mechanical degree of freedom.

    Attributes:
        key: short name; states ``theta_<key>``/``omega_<key>`` (or ``x_``/``v_``).
        doc: meaning.
        inertia: ``p -> J`` [kg m^2] (rotational) or ``m`` [kg] (translational).
        translational: a sliding mass instead of a rotating inertia.
        motion: ``free``; ``speed`` (speed imposed by the input ``omega_<key>``, an ideal
            dynamometer; the angle stays a state); ``fixed`` (held at zero, no state).
        scale: ``p -> typical position`` [rad or m] for error control (1 when None).
    """

    key: str
    doc: str
    inertia: Callable[[Any], Any]
    translational: bool = False
    motion: str = "free"
    scale: Callable[[Any], Any] | None = None

    def __post_init__(self) -> None:
        if self.motion not in MOTIONS:
            raise ValueError(f"body {self.key}: motion must be one of {MOTIONS}, got {self.motion!r}")

    @property
    def pos(self) -> str:
        return ("x_" if self.translational else "theta_") + self.key

    @property
    def vel(self) -> str:
        return ("v_" if self.translational else "omega_") + self.key

    @property
    def pos_unit(self) -> str:
        return "m" if self.translational else "rad"

    @property
    def vel_unit(self) -> str:
        return "m/s" if self.translational else "rad/s"

    @property
    def force_unit(self) -> str:
        return "N" if self.translational else "N*m"


@dataclass(frozen=True)
class Contact:
    """A LuGre friction contact, declared once by the element that owns it.

    Its bristle state is ``p_<key>`` [m]; its outputs ``v_s_<key>`` (slip speed
    [m/s]), ``N_<key>`` (normal load [N]) and ``F_f_<key>`` (friction force along
    the slip [N]). ``friction`` is the dotted path of its :class:`ceps_ctrl.lugre.LuGre`
    parameters in the parameter set.
    """

    key: str
    doc: str
    friction: str

    @property
    def state(self) -> str:
        return f"p_{self.key}"

    def params(self, p: Any) -> lugre.LuGre:
        """The contact's LuGre parameters in the set ``p``."""
        obj = p
        for part in self.friction.split("."):
            obj = getattr(obj, part)
        return obj

    def signals(self) -> tuple[Signal, tuple[Signal, ...]]:
        """The bristle state and the three outputs of the contact."""
        st = Signal(self.state, "m", f"LuGre bristle state, {self.doc}")
        outs = (
            Signal(f"v_s_{self.key}", "m/s", f"slip speed, {self.doc}"),
            Signal(f"N_{self.key}", "N", f"normal load, {self.doc}"),
            Signal(f"F_f_{self.key}", "N", f"friction force, {self.doc}"),
        )
        return st, outs

    def evaluate(self, x: Vars, v: Any, N: Any, p: Any, v_eps: Any) -> tuple[Any, Any, dict[str, Any]]:
        """Friction ``F = mu(p, v) N`` [N], bristle rate [m/s] and outputs (:mod:`ceps_ctrl.lugre`)."""
        f = self.params(p)
        pb = x[self.state]
        F = lugre.coefficient(pb, v, f, v_eps) * N
        return F, lugre.bristle_rate(pb, v, f, v_eps), self.report(v, N, F)

    def report(self, v: Any, N: Any, F: Any) -> dict[str, Any]:
        """The contact's outputs from slip [m/s], normal load [N] and friction [N]."""
        return {f"v_s_{self.key}": v, f"N_{self.key}": N, f"F_f_{self.key}": F}


@dataclass
class ElementOut:
    """What an element returns: generalized force per port, state rates, outputs."""

    forces: dict[str, Any]
    xdot: dict[str, Any] = field(default_factory=dict)
    y: dict[str, Any] = field(default_factory=dict)


class Element:
    """A component with named ports (subclasses define ``name`` and ``evaluate``).

    Interface (subclasses override the properties they need):
        name: element name (unique in an assembly), a field of the subclass.
        ports: port name -> body key (``None``: the port is grounded). Two-port
            couplings name their ports ``a`` and ``b``.
        states, inputs, outputs: signals it owns / reads / provides (besides its
            contacts' signals, which are added automatically).
        contacts: its LuGre contacts.
        steady: output combinations whose rate vanishes when the mechanism moves
            steadily (a spring's torque, a mesh's flank-force difference).
    """

    name: str

    @property
    def ports(self) -> Mapping[str, str | None]:
        raise NotImplementedError

    @property
    def states(self) -> tuple[Signal, ...]:
        return ()

    @property
    def inputs(self) -> tuple[Signal, ...]:
        return ()

    @property
    def outputs(self) -> tuple[Signal, ...]:
        return ()

    @property
    def contacts(self) -> tuple[Contact, ...]:
        return ()

    @property
    def steady(self) -> tuple[Mapping[str, float], ...]:
        return ()

    def evaluate(self, fl: Mapping[str, Flange], x: Vars, u: Vars, p: Any) -> ElementOut:
        raise NotImplementedError

    def ratio(self, p: Any) -> Any:
        """Speed ratio ``v_b / v_a`` at zero deflection (rigid limit) [1, m/rad or rad/m]."""
        raise TypeError(f"element {self.name} cannot be made rigid")

    def rigid(self, fl: Mapping[str, Flange], x: Vars, u: Vars, p: Any, f_a: Any) -> ElementOut:
        """Forces on ``a`` and ``b`` in the rigid limit when it applies ``f_a`` at port ``a``."""
        raise TypeError(f"element {self.name} cannot be made rigid")

    def potential(self, fl: Mapping[str, Flange], x: Vars, p: Any) -> Any:
        """Stored energy [J] (0 for elements that store none)."""
        return 0.0

    def scales(self, p: Any) -> dict[str, Any]:
        """Typical magnitude of each own state (contacts excluded), for error control."""
        return {}

    def all_states(self) -> tuple[Signal, ...]:
        return tuple(self.states) + tuple(c.signals()[0] for c in self.contacts)

    def all_outputs(self) -> tuple[Signal, ...]:
        return tuple(self.outputs) + tuple(s for c in self.contacts for s in c.signals()[1])


@dataclass(frozen=True, kw_only=True)
class OnePort(Element):
    """An element acting on one body, at port ``a``."""

    a: str

    @property
    def ports(self) -> dict[str, str | None]:
        return {"a": self.a}


@dataclass(frozen=True, kw_only=True)
class TwoPort(Element):
    """An element between two bodies, ports ``a`` and ``b`` (``b = None``: grounded)."""

    a: str
    b: str | None

    @property
    def ports(self) -> dict[str, str | None]:
        return {"a": self.a, "b": self.b}


@dataclass(frozen=True, kw_only=True)
class SpringDamper(TwoPort):
    """Linear spring-damper between ports ``a`` and ``b``: ``T = k (q_a - q_b) + c (v_a - v_b)``.

    It applies ``-T`` at ``a`` and ``+T`` at ``b`` [N m or N]; its output ``name`` is
    ``T``. ``b = None`` grounds port ``b``. ``k`` [N m/rad or N/m] and ``c``
    [N m s/rad or N s/m] are functions of ``(p, u)`` so a rig may take them as inputs.
    Rigid limit: ratio 1, no loss (the damper does no work when rigid).
    """

    name: str
    doc: str
    k: Callable[[Any, Vars], Any]
    c: Callable[[Any, Vars], Any]
    unit: str = "N*m"
    extra_inputs: tuple[Signal, ...] = ()

    @property
    def inputs(self) -> tuple[Signal, ...]:
        return self.extra_inputs

    @property
    def outputs(self) -> tuple[Signal, ...]:
        return (Signal(self.name, self.unit, self.doc),)

    @property
    def steady(self) -> tuple[Mapping[str, float], ...]:
        return ({self.name: 1.0},)

    def evaluate(self, fl: Mapping[str, Flange], x: Vars, u: Vars, p: Any) -> ElementOut:
        a, b = fl["a"], fl["b"]
        T = self.k(p, u) * (a.q - b.q) + self.c(p, u) * (a.v - b.v)
        return ElementOut({"a": -T, "b": T}, {}, {self.name: T})

    def ratio(self, p: Any) -> Any:
        return 1.0

    def rigid(self, fl: Mapping[str, Flange], x: Vars, u: Vars, p: Any, f_a: Any) -> ElementOut:
        return ElementOut({"a": f_a, "b": -f_a}, {}, {self.name: -f_a})

    def potential(self, fl: Mapping[str, Flange], x: Vars, p: Any) -> Any:
        d = fl["a"].q - fl["b"].q
        return 0.5 * self.k(p, Vars({})) * d * d


@dataclass(frozen=True, kw_only=True)
class Effort(OnePort):
    """An external force or torque from an input, applied at port ``a``: ``f = u[input]``."""

    name: str
    signal: Signal

    @property
    def inputs(self) -> tuple[Signal, ...]:
        return (self.signal,)

    def evaluate(self, fl: Mapping[str, Flange], x: Vars, u: Vars, p: Any) -> ElementOut:
        return ElementOut({"a": u[self.signal.name]})


@dataclass(frozen=True)
class Mechanism:
    """What an assembly knows beyond the Model: bodies, elements, rigid groups, contacts."""

    bodies: tuple[Body, ...]
    elements: tuple[Element, ...]
    groups: Mapping[str, tuple[str, ...]]
    ratios: Callable[[Any], dict[str, Any]]

    @property
    def contacts(self) -> tuple[Contact, ...]:
        return tuple(c for e in self.elements for c in e.contacts)

    def state_bodies(self) -> list[Body]:
        """Bodies that carry states: free and speed-imposed bodies not merged into a group."""
        merged = {k for members in self.groups.values() for k in members}
        return [b for b in self.bodies if b.motion != "fixed" and b.key not in merged]

    @property
    def positions(self) -> tuple[str, ...]:
        return tuple(b.pos for b in self.state_bodies())

    def steady_outputs(self) -> tuple[Mapping[str, float], ...]:
        """Spring loads whose rate vanishes in steady motion (compliant elements only)."""
        inner = self._inner_elements()
        return tuple(s for e in self.elements if e.name not in inner for s in e.steady)

    def _inner_elements(self) -> set[str]:
        grp = self._group_of()
        out = set()
        for e in self.elements:
            keys = [k for k in e.ports.values() if k is not None]
            if len(keys) == 2 and grp.get(keys[0]) is not None and grp.get(keys[0]) == grp.get(keys[1]):
                out.add(e.name)
        return out

    def _group_of(self) -> dict[str, str]:
        out = {}
        for ref, members in self.groups.items():
            out[ref] = ref
            for k in members:
                out[k] = ref
        return out

    def reflected_inertia(self, ref: str, p: Any) -> Any:
        """Inertia of rigid group ``ref`` at its coordinate, ``sum_i J_i r_i^2`` [kg m^2 or kg]."""
        r = self.ratios(p)
        by_key = {b.key: b for b in self.bodies}
        return sum(by_key[k].inertia(p) * r[k] * r[k] for k in (ref, *self.groups.get(ref, ())))

    def state_scales(self, p: Any) -> dict[str, float]:
        """Typical magnitude of every state (positions, speeds, element states, bristles)."""
        out: dict[str, float] = {}
        for b in self.state_bodies():
            s = float(b.scale(p)) if b.scale is not None else 1.0
            out[b.pos] = out[b.vel] = s
        for e in self.elements:
            out.update({k: float(v) for k, v in e.scales(p).items()})
            for c in e.contacts:
                f = c.params(p)
                out[c.state] = f.mu_ba / f.sigma0
        return out


class Assembly:
    """Bodies and elements wired into a :class:`ceps_ctrl.model.Model` (module docstring).

    Args:
        name: model name.
        bodies: the bodies, in state order.
        elements: the elements (their states follow the bodies' in this order).
        param_cls: the parameter class every accessor reads.
        groups: rigid groups, reference body key -> other member keys (module docstring).
        outputs: names of the outputs to expose, in order (None: all available). Available:
            every body's position and speed (merged bodies included), every element's
            outputs, the derived outputs, and the inputs in ``passthrough``.
        derived: extra outputs ``(signals, fn)`` with ``fn(env) -> {name: expr}``; ``env.y``
            holds element outputs, ``env.flange(key)`` a body's flange and ``env.force(key)``
            the sum of element forces on a body (for a speed-imposed body, minus the torque
            its dynamometer applies).
        passthrough: extra inputs that no element reads, reported as outputs as they are
            (a signal only the sensors see, such as the vehicle speed).
        structure: structural options (strings) for the structure hash.
    """

    def __init__(
        self,
        name: str,
        bodies: Sequence[Body],
        elements: Sequence[Element],
        param_cls: type,
        groups: Mapping[str, Sequence[str]] | None = None,
        outputs: Sequence[str] | None = None,
        derived: tuple[Sequence[Signal], Callable[[Any], dict[str, Any]]] | None = None,
        passthrough: Sequence[Signal] = (),
        structure: Mapping[str, str] | None = None,
    ) -> None:
        self.name = name
        self.bodies = tuple(bodies)
        self.elements = tuple(elements)
        self.param_cls = param_cls
        self.groups = {k: tuple(v) for k, v in (groups or {}).items()}
        self.output_names = None if outputs is None else list(outputs)
        self.derived = derived
        self.passthrough = tuple(passthrough)
        self.structure = dict(structure or {})
        self._body = {b.key: b for b in self.bodies}
        self._check()
        self._edges = self._group_edges()

    # ----------------------------------------------------------------- checks
    def _check(self) -> None:
        keys = [b.key for b in self.bodies]
        if len(set(keys)) != len(keys):
            raise ValueError(f"{self.name}: duplicate body keys")
        names = [e.name for e in self.elements]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: duplicate element names")
        for e in self.elements:
            for port, k in e.ports.items():
                if k is not None and k not in self._body:
                    raise ValueError(f"{self.name}: element {e.name} port {port} names unknown body {k!r}")
        seen: set[str] = set()
        for ref, members in self.groups.items():
            for k in (ref, *members):
                if k not in self._body:
                    raise ValueError(f"{self.name}: rigid group {ref} names unknown body {k!r}")
                if self._body[k].motion != "free":
                    raise ValueError(f"{self.name}: body {k} in a rigid group must be free")
                if k in seen:
                    raise ValueError(f"{self.name}: body {k} is in two rigid groups")
                seen.add(k)

    def _group_edges(self) -> dict[str, list[tuple[Element, str, str]]]:
        """Per group, the joining elements as (element, body at a, body at b), checked to form a tree."""
        out: dict[str, list[tuple[Element, str, str]]] = {}
        for ref, members in self.groups.items():
            inside = {ref, *members}
            edges = []
            for e in self.elements:
                ks = [k for k in e.ports.values() if k is not None]
                if len(ks) == 2 and ks[0] in inside and ks[1] in inside:
                    if set(e.ports) != {"a", "b"}:
                        raise ValueError(f"{self.name}: element {e.name} joins group {ref} without a/b ports")
                    edges.append((e, e.ports["a"], e.ports["b"]))
            # a tree: connected with |members| edges
            if len(edges) != len(inside) - 1:
                raise ValueError(
                    f"{self.name}: rigid group {ref} must be joined by a tree of couplings "
                    f"({len(inside) - 1} elements), found {len(edges)}"
                )
            reach, frontier = {ref}, [ref]
            while frontier:
                k = frontier.pop()
                for _, a, b in edges:
                    for s, t in ((a, b), (b, a)):
                        if s == k and t not in reach:
                            reach.add(t)
                            frontier.append(t)
            if reach != inside:
                raise ValueError(f"{self.name}: rigid group {ref} is not connected: {sorted(inside - reach)}")
            out[ref] = edges
        return out

    # ------------------------------------------------------------- kinematics
    def ratios(self, p: Any) -> dict[str, Any]:
        """``r_i`` of every grouped body relative to its group's reference body (1 for others)."""
        r: dict[str, Any] = {b.key: 1.0 for b in self.bodies}
        for ref, edges in self._edges.items():
            known = {ref}
            while len(known) < len(edges) + 1:
                for e, a, b in edges:
                    if a in known and b not in known:
                        r[b] = r[a] * e.ratio(p)
                        known.add(b)
                    elif b in known and a not in known:
                        r[a] = r[b] / e.ratio(p)
                        known.add(a)
        return r

    def _side(self, ref: str, cut: Element, start: str) -> set[str]:
        """Bodies of group ``ref`` reachable from ``start`` without crossing element ``cut``."""
        edges = [(a, b) for e, a, b in self._edges[ref] if e is not cut]
        side, frontier = {start}, [start]
        while frontier:
            k = frontier.pop()
            for a, b in edges:
                for s, t in ((a, b), (b, a)):
                    if s == k and t not in side:
                        side.add(t)
                        frontier.append(t)
        return side

    # ------------------------------------------------------------------ signals
    def mechanism(self) -> Mechanism:
        return Mechanism(self.bodies, self.elements, self.groups, self.ratios)

    def _states(self) -> list[Signal]:
        mech = self.mechanism()
        out: list[Signal] = []
        for b in mech.state_bodies():
            out.append(Signal(b.pos, b.pos_unit, f"{b.doc} {'position' if b.translational else 'angle'}"))
            if b.motion == "free":
                out.append(Signal(b.vel, b.vel_unit, f"{b.doc} speed"))
        for e in self.elements:
            out.extend(e.all_states())
        return out

    def _inputs(self) -> list[Signal]:
        out: list[Signal] = []
        for b in self.bodies:
            if b.motion == "speed":
                out.append(Signal(b.vel, b.vel_unit, f"imposed {b.doc} speed"))
        for e in self.elements:
            for s in e.inputs:
                if s.name not in [o.name for o in out]:
                    out.append(s)
        out.extend(self.passthrough)
        return out

    def _available_outputs(self) -> dict[str, Signal]:
        av: dict[str, Signal] = {}
        for b in self.bodies:
            if b.motion != "fixed":
                av[b.pos] = Signal(b.pos, b.pos_unit, f"{b.doc} {'position' if b.translational else 'angle'}")
                av[b.vel] = Signal(b.vel, b.vel_unit, f"{b.doc} speed")
        for e in self.elements:
            for s in e.all_outputs():
                av[s.name] = s
        if self.derived is not None:
            for s in self.derived[0]:
                av[s.name] = s
        for s in self.passthrough:
            av[s.name] = s
        return av

    # ---------------------------------------------------------------- equations
    def _flanges(self, x: Vars, u: Vars, r: Mapping[str, Any]) -> dict[str, Flange]:
        grp = self.mechanism()._group_of()
        fl: dict[str, Flange] = {}
        for b in self.bodies:
            if b.motion == "fixed":
                fl[b.key] = GROUND
            elif b.key in grp:
                ref = self._body[grp[b.key]]
                fl[b.key] = Flange(r[b.key] * x[ref.pos], r[b.key] * x[ref.vel])
            elif b.motion == "speed":
                fl[b.key] = Flange(x[b.pos], u[b.vel])
            else:
                fl[b.key] = Flange(x[b.pos], x[b.vel])
        return fl

    @staticmethod
    def _port_flanges(e: Element, fl: Mapping[str, Flange]) -> dict[str, Flange]:
        return {port: (GROUND if k is None else fl[k]) for port, k in e.ports.items()}

    def equations(self, x: Vars, u: Vars, p: Any) -> tuple[dict[str, Any], dict[str, Any]]:
        """``(xdot, y)`` of the assembly (module docstring)."""
        r = self.ratios(p)
        fl = self._flanges(x, u, r)
        inner = {e.name for edges in self._edges.values() for e, _, _ in edges}
        E: dict[str, Any] = {b.key: 0.0 for b in self.bodies}
        xdot: dict[str, Any] = {}
        y: dict[str, Any] = {}
        for e in self.elements:
            if e.name in inner:
                continue
            out = e.evaluate(self._port_flanges(e, fl), x, u, p)
            self._collect(e, out, E, xdot, y)
        acc: dict[str, Any] = {}
        for ref, edges in self._edges.items():
            acc[ref] = self._group_acceleration(ref, edges, r, fl, E, x, u, p, xdot, y)
        mech = self.mechanism()
        for b in mech.state_bodies():
            if b.motion == "speed":
                xdot[b.pos] = u[b.vel]
                continue
            xdot[b.pos] = x[b.vel]
            xdot[b.vel] = acc[b.key] if b.key in acc else E[b.key] / b.inertia(p)
        for b in self.bodies:
            if b.motion != "fixed":
                y[b.pos], y[b.vel] = fl[b.key].q, fl[b.key].v
        for s in self.passthrough:
            y[s.name] = u[s.name]
        if self.derived is not None:
            y.update(self.derived[1](_Env(y, fl, E, u)))
        return xdot, y

    @staticmethod
    def _collect(e: Element, out: ElementOut, E: dict, xdot: dict, y: dict) -> None:
        for port, f in out.forces.items():
            k = e.ports[port]
            if k is not None:
                E[k] = E[k] + f
        xdot.update(out.xdot)
        y.update(out.y)

    def _group_acceleration(
        self, ref: str, edges: list[tuple[Element, str, str]], r: Mapping[str, Any],
        fl: Mapping[str, Flange], E: dict[str, Any], x: Vars, u: Vars, p: Any, xdot: dict, y: dict,
    ) -> Any:
        members = (ref, *self.groups[ref])
        J = sum(self._body[k].inertia(p) * r[k] * r[k] for k in members)
        F_ext = sum(r[k] * E[k] for k in members)
        acc0 = F_ext / J  # frictionless: the joining elements' constraint forces cancel
        Q = 0.0
        for e, a, b in edges:
            # summed in the group's order, not the set's: the graph (and its rounding) must not
            # depend on Python's string hashing, or every process builds and compiles another
            reach = self._side(ref, e, a)
            side = [k for k in members if k in reach]
            # the force the element applies at a: what the side needs beyond its external forces
            f_a = sum(r[k] * (self._body[k].inertia(p) * r[k] * acc0 - E[k]) for k in side) / r[a]
            out = e.rigid(self._port_flanges(e, fl), x, u, p, f_a)
            Q = Q + r[a] * out.forces["a"] + r[b] * out.forces["b"]
            xdot.update(out.xdot)
            y.update(out.y)
        return (F_ext + Q) / J

    def energy(self, x: Mapping[str, float], p: Any) -> float:
        """Kinetic plus stored energy ``sum J v^2 / 2 + sum_e V_e`` [J] (floats)."""
        xv = Vars(dict(x), "state")
        r = self.ratios(p)
        fl = self._flanges(xv, Vars({}, "input"), r)
        kin = sum(0.5 * b.inertia(p) * fl[b.key].v ** 2 for b in self.bodies if b.motion == "free")
        pot = sum(e.potential(self._port_flanges(e, fl), xv, p) for e in self.elements)
        return float(kin + pot)

    def model(self) -> Model:
        """The assembly as a :class:`ceps_ctrl.model.Model` with its :class:`Mechanism` attached."""
        av = self._available_outputs()
        names = list(av) if self.output_names is None else self.output_names
        missing = [n for n in names if n not in av]
        if missing:
            raise ValueError(f"{self.name}: outputs {missing} are not available; available: {list(av)}")
        m = Model(
            self.name,
            self._states(),
            self._inputs(),
            [av[n] for n in names],
            self.param_cls,
            self._selected(names),
            structure=self.structure | {"groups": repr(sorted(self.groups.items()))},
        )
        m.mechanism = self.mechanism()
        m.assembly = self
        return m

    def _selected(self, names: list[str]) -> Callable[[Vars, Vars, Any], tuple[dict, dict]]:
        def eq(x: Vars, u: Vars, p: Any) -> tuple[dict[str, Any], dict[str, Any]]:
            xdot, y = self.equations(x, u, p)
            return xdot, {n: y[n] for n in names}

        return eq


@dataclass(frozen=True)
class _Env:
    """What derived outputs may read (see :class:`Assembly`)."""

    y: Mapping[str, Any]
    flanges: Mapping[str, Flange]
    forces: Mapping[str, Any]
    u: Vars

    def flange(self, key: str) -> Flange:
        return self.flanges[key]

    def force(self, key: str) -> Any:
        return self.forces[key]
