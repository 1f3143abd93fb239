"""Compiled kernels: a cycle written once in numba's subset of Python, run compiled or interpreted.

A kernel is a plain Python function (and the functions it calls) that numba can compile: flat
float arrays in and out, parameters an array built once, no record. ``Kernel`` compiles *that very
function*: a copy of its code whose globals are re-bound to compiled copies of the functions it
calls from the kernel's modules (``compiled_copy``), behind one entry point that numba caches on
disk. Without numba, or with ``EBUS_COMPILED=0``, the caller runs the same function interpreted,
with the same results bit for bit (each kernel's tests check it). Every kernel of the project (the
plant's cycle, ``ebus_plant/compiled.py``; the BCU's estimate stage) goes through this module: one
switch, one compiler, one cache key, one note on the terminal.

``EBUS_COMPILED``: ``0`` runs every kernel interpreted, ``1`` compiled; unset, compiled when numba
is importable, unless a command prefers otherwise for a short run (``preferred``). numba keys its
on-disk cache (``__pycache__``) by the entry's code and closure, not by its callees': the entry is
a closure over a hash of every source a compiled function comes from (``source_hash``), so a
source change recompiles and a stale cache is never used. A first call that takes long (a cold
cache: numba compiles) says so on the terminal.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import threading
import time
import types
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

numba: Any = None  # imported on first use (importing numba costs about a second)

ENV_SWITCH = "EBUS_COMPILED"
_OLD_SWITCH = "EBUS_PLANT_COMPILED"  # the plant-only switch it replaced: read no more, named
COMPILE_NOTE_S = 3.0  # a first call this long compiles (a cache load takes about 1 s)
_preferred: bool | None = None  # set by `preferred` (a command's choice); None: use it


def switch() -> str | None:
    """``EBUS_COMPILED`` as set ("0", "1", or None when unset or empty); ValueError naming it
    for any other value (a typo must not silently pick one path)."""
    value = os.environ.get(ENV_SWITCH) or None
    if value not in (None, "0", "1"):
        raise ValueError(
            f"{ENV_SWITCH}={value!r}: use 0 (kernels interpreted) or 1 (compiled), or leave it unset"
        )
    return value


def available() -> bool:
    """True when kernels are to run compiled: numba importable and not switched off
    (``EBUS_COMPILED=0``; ``=1`` forces it on; unset, a command's `preferred` choice)."""
    global numba, _OLD_SWITCH
    value = switch()
    if _OLD_SWITCH:  # looked for once (a kernel asks every call)
        if _OLD_SWITCH in os.environ:
            print(f"ebus: {_OLD_SWITCH} is ignored: {ENV_SWITCH} replaces it", file=sys.stderr)
        _OLD_SWITCH = ""
    if value == "0" or (value is None and _preferred is False):
        return False
    if numba is None:
        try:
            import numba as nb
        except ImportError:  # a colcon install without numba: interpreted
            return False
        numba = nb
    return True


@contextlib.contextmanager
def preferred(use: bool) -> Iterator[None]:
    """Within the block, kernels run compiled only if ``use`` (unless ``EBUS_COMPILED`` says
    otherwise); restored after."""
    global _preferred
    before, _preferred = _preferred, use
    try:
        yield
    finally:
        _preferred = before


def source_hash(files: Iterable[str | Path]) -> str:
    """The cache key of a kernel: a hash of its source files (and this module's)."""
    h = hashlib.sha256()
    for f in (__file__, *files):
        h.update(Path(f).read_bytes())
    return h.hexdigest()[:16]


def compiled_copy(
    f: Any,
    modules: Iterable[str],
    memo: dict[Any, Any],
    substitutes: Mapping[Any, Any] | None = None,
) -> Any:
    """A numba-compiled copy of function ``f``: its own code object, its globals re-bound so that
    the functions it calls from ``modules`` (module names) are compiled copies too (``memo``: the
    copies made so far, by original; ``substitutes``: function -> the one to compile instead)."""
    subs = substitutes or {}
    f = subs.get(f, f)
    done = memo.get(f)
    if done is not None:
        return done
    names = frozenset(modules)
    g = dict(f.__globals__)
    for name in f.__code__.co_names:
        v = g.get(name)
        if isinstance(v, types.FunctionType) and subs.get(v, v).__module__ in names:
            g[name] = compiled_copy(v, names, memo, subs)
    copy = types.FunctionType(f.__code__, g, f.__name__, f.__defaults__, f.__closure__)
    done = numba.njit(copy)
    memo[f] = done
    return done


def _make_entry(source_hash: str) -> Any:
    """The template of every kernel's entry point: a closure over the sources' hash (numba keys
    its on-disk cache by the function's code and its closure), calling ``F.kernel`` (``F``: the
    kernel's own namespace, a global of each entry's copy; numba resolves it when it compiles)."""

    def entry(*args: Any) -> Any:
        if source_hash == "":  # the sources' hash keys the on-disk cache (module docstring)
            return 0
        return F.kernel(*args)  # noqa: F821 (a global of each copy, `Kernel._build`)

    return entry


class Kernel:
    """One kernel: ``fn`` (its top function) compiled with the functions it calls from
    ``modules`` (module objects, hashed with ``hashed``: further sources its layout comes from),
    or run as it is. ``label`` names it in the terminal note ("the plant's cycle"), with
    ``compile_s``, how long compiling it takes on this project's 2-core machine (docs/SPEED.md)."""

    def __init__(
        self,
        fn: Callable[..., Any],
        modules: Iterable[types.ModuleType],
        label: str,
        *,
        compile_s: float,
        hashed: Iterable[types.ModuleType] = (),
        substitutes: Mapping[Any, Any] | None = None,
    ) -> None:
        self.fn, self.label, self.compile_s = fn, label, compile_s
        self.modules = tuple(modules)
        self.hashed_modules = (*self.modules, *hashed)
        self.source_hash = source_hash(m.__file__ for m in self.hashed_modules if m.__file__)
        self.substitutes = dict(substitutes or {})
        self.memo: dict[Any, Any] = {}  # original function -> its compiled copy
        self._dispatcher: Any = None
        self._entries: dict[tuple, Any] = {}  # argument types -> the compiled entry point

    def dispatcher(self) -> Any:
        """The compiled entry point's numba dispatcher (built on first use: compiling imports
        every function it calls); RuntimeError when compiled kernels are not available."""
        if self._dispatcher is None:
            if not available():
                raise RuntimeError(f"compiled kernels need numba (and {ENV_SWITCH} != 0)")
            names = {m.__name__ for m in self.modules}
            ns = types.ModuleType(f"{self.fn.__module__}.F")
            ns.kernel = compiled_copy(self.fn, names, self.memo, self.substitutes)
            template = _make_entry(self.source_hash)
            g = {"F": ns, "__name__": __name__}
            entry = types.FunctionType(
                template.__code__, g, template.__name__, None, template.__closure__
            )
            entry.__qualname__ = template.__qualname__
            self._dispatcher = numba.njit(cache=True)(entry)
        return self._dispatcher

    def loaded(self) -> bool:
        """Whether this process has compiled or loaded the kernel already (its cost is paid)."""
        return self._dispatcher is not None and bool(self._dispatcher.overloads)

    def prepare(self, warm: Callable[[Any], Any], p: Any = None) -> None:
        """``warm(p)`` (the kernel's own: a call on rows of parameters ``p``, None the shipped
        ones) if kernels run compiled and this process has not loaded the kernel yet, so that a
        first cycle does not wait for it (a realtime node would miss its first deadlines)."""
        if available() and not self.loaded():
            warm(p)

    def call(self, *args: Any) -> Any:
        """The compiled kernel on ``args`` (its entry point kept per the arguments' Python types:
        a caller passes the same kinds of argument every call)."""
        key = tuple(map(type, args))
        entry = self._entries.get(key)
        if entry is not None:
            return entry(args)
        out, self._entries[key] = self.first_call(args)
        return out

    def first_call(self, args: tuple) -> tuple[Any, Any]:
        """(the compiled kernel on ``args``, its entry point for their types): through numba's
        dispatcher (it compiles, or loads its cache, for these types), then the entry point,
        ``entry((arg, ...))``, for the next calls: the dispatcher would type every argument
        again each call."""
        d = self.dispatcher()
        out = d(*args) if d.overloads else self._first_call(d, args)
        sig = (numba.types.Tuple(tuple(d.typeof_pyval(a) for a in args)),)
        return out, d.overloads[sig].entry_point

    def _first_call(self, d: Any, args: tuple) -> Any:
        """The process's first call: numba compiles the kernel or loads it from its cache; a note
        on the terminal if that takes long (a cold cache). Only here: a thread started within
        every run could be cut by a sweep point's timeout (an exception raised asynchronously in
        the point's thread) and leave the threading module's lock held."""
        t0 = time.perf_counter()
        note = threading.Timer(COMPILE_NOTE_S, self._compiling_note)
        note.daemon = True
        note.start()
        try:
            out = d(*args)
        finally:
            note.cancel()
        took = time.perf_counter() - t0
        if took > COMPILE_NOTE_S:
            print(
                f"ebus: compiled {self.label} in {took:.0f} s (numba, cached for the next runs)",
                file=sys.stderr,
            )
        return out

    def _compiling_note(self) -> None:
        print(
            f"ebus: compiling {self.label} (numba, about {self.compile_s:.0f} s; once per "
            f"checkout and change of its sources; {ENV_SWITCH}=0 runs it interpreted instead)...",
            file=sys.stderr,
            flush=True,
        )
