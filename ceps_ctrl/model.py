"""Model container: named signals, dynamics ``x' = f(x, u, p)`` and outputs ``y = h(x, u, p)``.

A model is its structure (signal names and equations) kept apart from its values
(a parameter object). The equations are one Python function written against
named variables; it is evaluated once with CasADi symbols to build the
Functions ``f`` and ``h``, and can be evaluated with floats as plain Python.
Nobody outside this module indexes a state vector by position: use
:meth:`Model.index`, :meth:`Model.vector` and :meth:`Model.named`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import SignalError


@dataclass(frozen=True)
class Signal:
    """A named scalar signal with its SI unit and meaning."""

    name: str
    unit: str
    doc: str


class Vars:
    """Read-only namespace of named values: ``x.theta_sw`` or ``x["theta_sw"]``."""

    __slots__ = ("_d", "_kind")

    def __init__(self, values: Mapping[str, Any], kind: str = "signal") -> None:
        object.__setattr__(self, "_d", dict(values))
        object.__setattr__(self, "_kind", kind)

    def __getattr__(self, name: str) -> Any:
        try:
            return self._d[name]
        except KeyError:
            raise SignalError(name, self._kind, list(self._d)) from None

    def __getitem__(self, name: str) -> Any:
        return self.__getattr__(name)

    def __contains__(self, name: str) -> bool:
        return name in self._d

    def keys(self) -> list[str]:
        return list(self._d)


Equations = Callable[[Vars, Vars, Any], tuple[dict[str, Any], dict[str, Any]]]


def _names(sigs: Sequence[Signal]) -> list[str]:
    return [s.name for s in sigs]


class _NamedSignals:
    """Named access to the declared ``states``, ``inputs`` and ``outputs`` and the ``param_cls`` vector.

    What a continuous :class:`Model` and a sampled :class:`DiscreteModel` share: a vector of a
    kind is indexed by signal name, never by position.
    """

    states: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    param_cls: type

    @property
    def state_names(self) -> list[str]:
        return _names(self.states)

    @property
    def input_names(self) -> list[str]:
        return _names(self.inputs)

    @property
    def output_names(self) -> list[str]:
        return _names(self.outputs)

    def signals(self, kind: str) -> tuple[Signal, ...]:
        """The declared signals of ``kind`` ("state", "input" or "output")."""
        return {"state": self.states, "input": self.inputs, "output": self.outputs}[kind]

    def index(self, kind: str, name: str) -> int:
        """Position of signal ``name`` of ``kind``; a SignalError lists the names."""
        names = _names(self.signals(kind))
        try:
            return names.index(name)
        except ValueError:
            raise SignalError(name, kind, names) from None

    def unit(self, kind: str, name: str) -> str:
        return self.signals(kind)[self.index(kind, name)].unit

    def vector(self, kind: str, values: Mapping[str, float] | None = None) -> np.ndarray:
        """A vector of ``kind`` from a name -> value map (unnamed entries are 0)."""
        sigs = self.signals(kind)
        out = np.zeros(len(sigs))
        for name, v in (values or {}).items():
            out[self.index(kind, name)] = v
        return out

    def named(self, kind: str, vec: np.ndarray) -> dict[str, np.ndarray]:
        """Split a vector (or an array with signals along axis 0) into a name map."""
        vec = np.asarray(vec)
        return {s.name: vec[i] for i, s in enumerate(self.signals(kind))}

    def pvec(self, params: Any) -> np.ndarray:
        """The parameter vector of ``params`` in the model's order."""
        if not isinstance(params, self.param_cls):
            raise TypeError(f"expected {self.param_cls.__name__}, got {type(params).__name__}")
        return np.asarray(param_sets.flatten(params), dtype=float)


class Model(_NamedSignals):
    """A continuous-time model with named states, inputs, outputs and parameters.

    Args:
        name: model name (used in Function names and cache keys).
        states, inputs, outputs: signal declarations.
        param_cls: the frozen parameter dataclass the equations read.
        equations: ``(x, u, p) -> (xdot, y)``, dicts keyed by state/output name.
        structure: structural options (strings) that shaped the equations; part of
            the structure hash.
    """

    def __init__(
        self,
        name: str,
        states: Sequence[Signal],
        inputs: Sequence[Signal],
        outputs: Sequence[Signal],
        param_cls: type,
        equations: Equations,
        structure: Mapping[str, str] | None = None,
        concrete: Any = None,
    ) -> None:
        self.name = name
        self.states = tuple(states)
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        self.param_cls = param_cls
        self.equations = equations
        self.structure = dict(structure or {})
        self._concrete = concrete
        self._abcd: ca.Function | None = None
        # set by ceps_ctrl.mechanics.Assembly.model(): bodies, elements, contacts, groups
        self.mechanism: Any = None
        for kind, sigs in (("state", states), ("input", inputs), ("output", outputs)):
            names = _names(sigs)
            if len(set(names)) != len(names):
                raise ValueError(f"duplicate {kind} names in {name}")
        self.param_names = [n for n, _ in param_sets.float_leaves(param_cls, concrete)]
        self._build()

    # -- construction -------------------------------------------------------
    def _build(self) -> None:
        x = ca.SX.sym("x", len(self.states))
        u = ca.SX.sym("u", len(self.inputs))
        p = ca.SX.sym("p", len(self.param_names))
        xdot, y = self.equations(
            self._vars("state", x),
            self._vars("input", u),
            param_sets.symbolic(self.param_cls, p, self._concrete),
        )
        self._check_keys("state derivative", xdot, self.state_names)
        self._check_keys("output", y, self.output_names)
        xd = ca.vertcat(*[xdot[n] for n in self.state_names])
        yy = ca.vertcat(*[y[n] for n in self.output_names])
        self.x_sym, self.u_sym, self.p_sym = x, u, p
        self.xdot_sym, self.y_sym = xd, yy
        self.f = ca.Function(f"{self.name}_f", [x, u, p], [xd], ["x", "u", "p"], ["xdot"])
        self.h = ca.Function(f"{self.name}_h", [x, u, p], [yy], ["x", "u", "p"], ["y"])

    def _vars(self, kind: str, v: ca.SX) -> Vars:
        sigs = {"state": self.states, "input": self.inputs}[kind]
        return Vars({s.name: v[i] for i, s in enumerate(sigs)}, kind)

    @staticmethod
    def _check_keys(what: str, got: Mapping[str, Any], want: list[str]) -> None:
        missing = [n for n in want if n not in got]
        extra = [n for n in got if n not in want]
        if missing or extra:
            raise ValueError(f"{what}: missing {missing}, undeclared {extra}")

    # -- sizes ----------------------------------------------------------------
    @property
    def nx(self) -> int:
        return len(self.states)

    @property
    def nu(self) -> int:
        return len(self.inputs)

    @property
    def ny(self) -> int:
        return len(self.outputs)

    # -- evaluation -------------------------------------------------------------
    def evaluate(self, x: Mapping[str, float], u: Mapping[str, float], params: Any) -> tuple[dict, dict]:
        """Evaluate the equations with plain floats (no CasADi): ``(xdot, y)`` dicts."""
        xv = {n: float(x.get(n, 0.0)) for n in self.state_names}
        uv = {n: float(u.get(n, 0.0)) for n in self.input_names}
        return self.equations(Vars(xv, "state"), Vars(uv, "input"), params)

    def jacobians(self) -> ca.Function:
        """``(x, u, p) -> (A, B, C, D)``: exact Jacobians of ``f`` and ``h`` (built once per model)."""
        if self._abcd is None:
            x, u, p = self.x_sym, self.u_sym, self.p_sym
            jac = [ca.jacobian(e, v) for e in (self.xdot_sym, self.y_sym) for v in (x, u)]
            names = (["x", "u", "p"], ["A", "B", "C", "D"])
            self._abcd = ca.Function(f"{self.name}_abcd", [x, u, p], jac, *names)
        return self._abcd

    def integrator(
        self,
        name: str,
        t0: float,
        t_out: Sequence[float],
        scale: np.ndarray,
        rtol: float,
        atol: float,
        max_steps: int = 200000,
    ) -> ca.Function:
        """CVODES (BDF, variable order, Newton with the exact Jacobian) over the output grid ``t_out`` [s]
        from ``t0`` [s], in the scaled states ``z = x / s``: ``z' = f(s z, u, p) / s``.

        One absolute tolerance ``atol`` [1] then serves states of very different size (angles in
        rad, LuGre bristles in um). The input ``u`` is held piecewise constant over the output grid
        (CasADi >= 3.6). Call with ``x0 = x / s``; ``xf`` is ``z`` on the grid.
        """
        s = np.asarray(scale, float)
        z = ca.SX.sym("z", self.nx)
        dae = {"x": z, "u": self.u_sym, "p": self.p_sym, "ode": self.f(z * s, self.u_sym, self.p_sym) / s}
        opts = {"abstol": atol, "reltol": rtol, "max_num_steps": max_steps}
        return ca.integrator(name, "cvodes", dae, float(t0), [float(t) for t in t_out], opts)

    def to_nlsys(self, params: Any, name: str | None = None) -> Any:
        """The model with parameter set ``params`` as a python-control ``NonlinearIOSystem``.

        ``x' = f(x, u, p)``, ``y = h(x, u, p)`` with the model's signal names, so it
        interconnects by name (:func:`control.interconnect`) and simulates with
        :func:`control.input_output_response`.
        """
        import control as ct

        pv = self.pvec(params)
        f, h = self.f, self.h
        return ct.nlsys(
            lambda t, x, u, _p: np.array(f(x, u, pv)).ravel(),
            lambda t, x, u, _p: np.array(h(x, u, pv)).ravel(),
            states=self.state_names,
            inputs=self.input_names,
            outputs=self.output_names,
            name=name or self.name,
        )

    def structure_hash(self) -> str:
        """Hash of the model's structure (names, equations' expression graph, options)."""
        h = hashlib.sha256()
        h.update(self.name.encode())
        for kind in ("state", "input", "output"):
            h.update(("|".join(_names(self.signals(kind)))).encode())
        h.update("|".join(self.param_names).encode())
        h.update(repr(sorted(self.structure.items())).encode())
        h.update(str(self.xdot_sym).encode())
        h.update(str(self.y_sym).encode())
        return h.hexdigest()[:16]


Update = Callable[[Vars, Vars, Any], tuple[dict[str, Any], dict[str, Any]]]


class DiscreteModel(_NamedSignals):
    """A sampled system ``xc[k+1], y[k] = F(xc[k], u[k], p)`` with named signals.

    Assist laws are DiscreteModels: their inputs are sensor samples, their
    outputs commands (e.g. ``i_tgt``), and ``Ts`` their sample period [s].
    """

    def __init__(
        self,
        name: str,
        states: Sequence[Signal],
        inputs: Sequence[Signal],
        outputs: Sequence[Signal],
        param_cls: type,
        update: Update,
        Ts: float,
        structure: Mapping[str, str] | None = None,
        concrete: Any = None,
        frozen: Sequence[str] = (),
    ) -> None:
        self.name = name
        self.states = tuple(states)
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        self.param_cls = param_cls
        self.update = update
        self.Ts = float(Ts)
        # states a linearisation holds at their values (an observer's covariance: the loop's
        # small signals do not move it), see ceps_ctrl.linearize.linearize_discrete
        self.frozen = tuple(frozen)
        for n in self.frozen:
            if n not in [s.name for s in self.states]:
                raise ValueError(f"{name}: frozen state {n!r} is not a state")
        self.structure = dict(structure or {})
        self.param_names = [n for n, _ in param_sets.float_leaves(param_cls, concrete)]
        xc = ca.SX.sym("xc", len(self.states))
        u = ca.SX.sym("m", len(self.inputs))
        p = ca.SX.sym("pc", len(self.param_names))
        xv = Vars({s.name: xc[i] for i, s in enumerate(self.states)}, "controller state")
        uv = Vars({s.name: u[i] for i, s in enumerate(self.inputs)}, "controller input")
        nxt, y = update(xv, uv, param_sets.symbolic(param_cls, p, concrete))
        Model._check_keys("next state", nxt, _names(self.states))
        Model._check_keys("output", y, _names(self.outputs))
        self.F = ca.Function(
            f"{name}_F",
            [xc, u, p],
            [ca.vertcat(*[nxt[s.name] for s in self.states]), ca.vertcat(*[y[s.name] for s in self.outputs])],
            ["xc", "u", "p"],
            ["xc_next", "y"],
        )
        self._sym = (xc, u, p, nxt, y)
        self._abcd: ca.Function | None = None

    def jacobians(self) -> ca.Function:
        """``(xc, m, pc) -> (A, B, C, D)``: exact Jacobians of the update and the outputs."""
        if self._abcd is None:
            xc, u, p, _, _ = self._sym
            nxt, y = self.F(xc, u, p)
            jac = [ca.jacobian(e, v) for e in (nxt, y) for v in (xc, u)]
            names = (["xc", "m", "pc"], ["A", "B", "C", "D"])
            self._abcd = ca.Function(f"{self.name}_abcd", [xc, u, p], jac, *names)
        return self._abcd

    def step(self, xc: Mapping[str, float], u: Mapping[str, float], params: Any) -> tuple[dict, dict]:
        """One update with plain floats: ``(next state, outputs)`` dicts."""
        xv = Vars({n: float(xc.get(n, 0.0)) for n in self.state_names}, "controller state")
        uv = Vars({n: float(u.get(n, 0.0)) for n in self.input_names}, "controller input")
        return self.update(xv, uv, params)

    def structure_hash(self) -> str:
        h = hashlib.sha256()
        h.update(self.name.encode())
        h.update(repr(sorted(self.structure.items())).encode())
        h.update(self.F.serialize().encode())
        return h.hexdigest()[:16]
