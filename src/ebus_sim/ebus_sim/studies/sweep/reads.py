"""Which BCU parameters each strategy reads, found in the strategies' own source (for `ebus sweep`'s
warning on a swept parameter a strategy ignores).

A strategy's reads are the `BcuParams` fields its ``command`` method reads, directly or through
the functions it calls (followed by name into the ``ebus_bcu`` package, ``self.`` methods on the
strategy's own class, and `BcuParams` properties such as ``lambda_star``). A read is
``NAME.field`` where ``NAME`` is an argument annotated ``BcuParams`` (``p: BcuParams``, as every
strategy function has it) or ``self`` inside a `BcuParams` property; an `Estimate` field is read
as ``est.field`` (``est`` annotated `Estimate`) or, in row code, by its offset's name
(``est[E_SLIP + i]``, ebus_bcu.rows). Nothing is listed by hand: the answer is the code's, so it
cannot drift from it. tests/unit/test_sweep_reads.py checks it against
the reads recorded while the BCU runs (none escapes it) and against the runs themselves (the
parameters a strategy is said to ignore change nothing of its stop).

Only what the strategy units read counts: the stages every strategy shares (estimate, supervise,
actuate, warning) also read parameters, some of them only to compute terms for the strategies
that use them (the estimate stage's phase-plane T_dyna reads ``slip_target`` for every
strategy). A parameter no strategy reads is no strategy's own, and nothing is said about it.
A strategy that falls back to ``friction_only`` on an MCU or CAN fault (every one but
``no_abs``, stages/supervise.py) reads what ``friction_only`` reads too.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import textwrap
from collections.abc import Iterable, Sequence
from functools import cache
from typing import Any

PACKAGE = "ebus_bcu"
PARAMS_CLASS = "BcuParams"
ESTIMATE_CLASS = "Estimate"
ESTIMATE_OFFSET_PREFIX = "E_"  # an `Estimate` row's offsets (ebus_bcu.rows.E_*)
#: the estimate stage's kernel body, and the call in it that writes the `Estimate` row by field
ESTIMATE_BODY = "estimate_rows"
ESTIMATE_WRITER = "put_estimate"
BCU_PREFIX = "bcu."


@cache
def _params_class() -> type:
    from ebus_bcu.params import BcuParams

    return BcuParams


@cache
def _fields() -> frozenset[str]:
    return frozenset(f.name for f in dataclasses.fields(_params_class()))


def _properties() -> dict[str, property]:
    cls = _params_class()
    return {n: v for n, v in inspect.getmembers(cls, lambda v: isinstance(v, property))}


def _annotated(node: ast.expr | None, cls: str) -> bool:
    if isinstance(node, ast.Name):
        return node.id == cls
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value == cls
    return False


def _arg_names(tree: ast.AST, cls: str) -> set[str]:
    """The argument names annotated ``cls`` in every function of ``tree``."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            a = node.args
            for arg in (*a.posonlyargs, *a.args, *a.kwonlyargs):
                if _annotated(arg.annotation, cls):
                    names.add(arg.arg)
    return names


def _ours(obj: Any) -> bool:
    return inspect.isfunction(obj) and (obj.__module__ or "").split(".")[0] == PACKAGE


def _tree(func: Any) -> ast.AST:
    return ast.parse(textwrap.dedent(inspect.getsource(func)))


@cache
def _estimate_offsets() -> dict[str, tuple[int, str]]:
    """``E_*`` name -> (its offset, the `Estimate` field there): the names by which row code reads
    an `Estimate` row (ebus_bcu.rows)."""
    from ebus_bcu import rows

    at = {f.at: f.name for f in rows.ESTIMATE.fields}
    return {
        n: (v, at[v])
        for n, v in vars(rows).items()
        if n.startswith(ESTIMATE_OFFSET_PREFIX) and isinstance(v, int) and v in at
    }


class _Reader:
    """Walks functions from a start and collects the `BcuParams` fields they read and the
    `Estimate` fields (see the module docstring); ``skip``: functions not to enter."""

    def __init__(self, self_cls: type | None = None, skip: Iterable[Any] = ()) -> None:
        self.self_cls = self_cls
        self.seen: set[Any] = set(skip)
        self.reads: set[str] = set()
        self.est_fields: set[str] = set()

    def function(self, func: Any, params_self: bool = False) -> None:
        if func in self.seen:
            return
        self.seen.add(func)
        tree = _tree(func)
        names = _arg_names(tree, PARAMS_CLASS) | ({"self"} if params_self else set())
        est_names = _arg_names(tree, ESTIMATE_CLASS)
        glb = func.__globals__
        props = _properties()
        offsets = _estimate_offsets()
        for node in ast.walk(tree):
            if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load):
                target = glb.get(node.id)
                if _ours(target):
                    self.function(target)
                elif node.id in offsets and target == offsets[node.id][0]:
                    self.est_fields.add(offsets[node.id][1])  # row code: est[E_SLIP + i]
            elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                base = node.value.id
                if base in names:
                    if node.attr in _fields():
                        self.reads.add(node.attr)
                    elif node.attr in props:
                        self.function(props[node.attr].fget, params_self=True)
                    continue
                if base in est_names:
                    self.est_fields.add(node.attr)
                    continue
                if base == "self" and not params_self and self.self_cls is not None:
                    target = inspect.getattr_static(self.self_cls, node.attr, None)
                    if _ours(target):
                        self.function(target)
                    continue
                module = glb.get(base)
                if inspect.ismodule(module):
                    target = getattr(module, node.attr, None)
                    if _ours(target):
                        self.function(target)


def _callee(call: ast.expr, glb: dict[str, Any]) -> Any:
    f = call.func if isinstance(call, ast.Call) else None
    if isinstance(f, ast.Name):
        return glb.get(f.id)
    if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name):
        module = glb.get(f.value.id)
        return getattr(module, f.attr, None) if inspect.ismodule(module) else None
    return None


@cache
def _field_functions() -> dict[Any, frozenset[str]]:
    """The estimate stage's helpers whose results only become `Estimate` fields: function ->
    those fields (``t_st, t_dy = phase_plane_terms(...)``, used nowhere but in the kernel's
    ``put_estimate(out, field=name, ...)``)."""
    from ebus_bcu.stages import estimate as stage

    body = getattr(stage, ESTIMATE_BODY)
    tree = _tree(body)
    built = next(
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == ESTIMATE_WRITER
    )
    field_of = {  # variable name -> the field it becomes
        kw.value.id: kw.arg for kw in built.keywords if isinstance(kw.value, ast.Name)
    }
    inside = {id(n) for n in ast.walk(built)}
    loads: dict[str, int] = {}
    for n in ast.walk(tree):
        if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load) and id(n) not in inside:
            loads[n.id] = loads.get(n.id, 0) + 1
    out: dict[Any, frozenset[str]] = {}
    for n in ast.walk(tree):
        if not isinstance(n, ast.Assign) or len(n.targets) != 1:
            continue
        t = n.targets[0]
        names = [e.id for e in t.elts] if isinstance(t, ast.Tuple) else [getattr(t, "id", "")]
        func = _callee(n.value, body.__globals__)
        if _ours(func) and all(x in field_of and not loads.get(x) for x in names):
            out[func] = frozenset(field_of[x] for x in names)
    return out


@cache
def _field_reads() -> dict[str, frozenset[str]]:
    """`Estimate` field -> the parameters read only to compute it (`_field_functions`)."""
    out: dict[str, frozenset[str]] = {}
    for func, fields in _field_functions().items():
        r = _Reader()
        r.function(func)
        for f in fields:
            out[f] = out.get(f, frozenset()) | frozenset(r.reads)
    return out


@cache
def common_reads() -> frozenset[str]:
    """What the BCU step reads for every strategy: the stages (the strategy units, behind the
    step's dispatch on the strategy's code, and the estimate helpers of `_field_functions` left
    out)."""
    from ebus_bcu import bcu, strategies

    r = _Reader(skip=(*_field_functions(), strategies.strategy_row))
    r.function(bcu.step)
    return frozenset(r.reads)


@cache
def strategy_reads(strategy: str) -> frozenset[str]:
    """The `BcuParams` fields strategy ``strategy``'s own code reads (its ``command`` and what it
    calls), and those the estimate stage reads only for the `Estimate` fields it uses; without
    the fallback."""
    from ebus_bcu import strategies

    unit = strategies.get(strategy)
    reader = _Reader(type(unit))
    reader.function(inspect.getattr_static(type(unit), "command"))
    fields = _field_reads()
    via = [fields[f] for f in reader.est_fields if f in fields]
    return frozenset(reader.reads).union(*via)


@cache
def reads_in_effect(strategy: str) -> frozenset[str]:
    """What ``strategy``'s runs may read: its own reads and, unless it keeps itself in a fault
    (``no_abs``), the fallback strategy's."""
    from ebus_bcu import strategies
    from ebus_bcu.strategies.no_abs import NoAbs

    reads = strategy_reads(strategy)
    if strategy != NoAbs.name:
        reads |= strategy_reads(strategies.FALLBACK_STRATEGY)
    return reads


@cache
def strategy_parameters() -> frozenset[str]:
    """The strategies' own parameters: read by some strategy, not by the shared stages."""
    from ebus_bcu.strategies import STRATEGIES

    return frozenset().union(*(strategy_reads(s) for s in STRATEGIES)) - common_reads()


def ignores(strategy: str, key: str) -> bool:
    """True when ``key`` (``bcu.NAME``) is a strategy parameter that ``strategy`` never reads."""
    if not key.startswith(BCU_PREFIX):
        return False
    name = key[len(BCU_PREFIX) :]
    return name in strategy_parameters() and name not in reads_in_effect(strategy)


def ignored_warnings(keys: Iterable[str], strategy_names: Sequence[str]) -> list[str]:
    """One line per (swept key, strategy) whose strategy ignores the key."""
    lines = []
    for key in keys:
        using = [s for s in strategy_names if not ignores(s, key)]
        for s in strategy_names:
            if ignores(s, key):
                also = f" (used by {', '.join(using)} here)" if using else ""
                lines.append(
                    f"sweep: warning: strategy {s} does not use {key}{also}: its points differ "
                    "only in the other inputs"
                )
    return lines


__all__ = [
    "common_reads",
    "ignored_warnings",
    "ignores",
    "reads_in_effect",
    "strategy_parameters",
    "strategy_reads",
]
