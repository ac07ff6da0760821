"""Kernel assembly: the shared core and each law's compiled functions, named by their sources.

The core (:mod:`stratoship.engine.kernel`) is generated once per lane count (a constant
in its text) and kind, full or lean (:func:`core_text`: a lean core, for a batch with no
wind and no actuators, leaves their code out), compiled once and shared by every control
law; a law enters it as four compiled functions (``init``, ``command``, ``update``,
``park``) passed as numba first-class function values (``FunctionType``), so a law - the
user's own included - compiles only its own code. Both are written to the kernel
cache (:func:`cache_dir`) as modules whose names hash their text, the package's sources
and a plugin's file, and imported from there; numba caches their compiled code next to
them. numba's cache does not notice a change to a helper in another file that a function
inlines; a module named by the hash of every source it can inline cannot be stale.

The first use of the core or of a law compiles it (announced once on stderr); later
processes load it from the cache.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.util
import inspect
import os
import platform
import re
import subprocess
import sys
import tempfile
import threading
import types
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numba
from numba import types as nbt
from numba.core import cpu as _nb_cpu
from numba.core.options import TargetOptions as _TargetOptions

from stratoship.engine import numba_inline, numba_liveness

if TYPE_CHECKING:
    from stratoship.control.base import ControlLaw

__all__ = [
    "COMPILE_NOTICE",
    "FRONT_END",
    "KernelError",
    "bound_law_functions",
    "cache_dir",
    "compile_elsewhere",
    "core_function",
    "core_is_compiled",
    "is_compiled",
    "kernel_sources",
    "law_functions",
    "law_is_compiled",
    "law_stepper",
    "source_digest",
]

_PACKAGE: Final = Path(__file__).resolve().parent.parent
_LOCK = threading.RLock()
_MODULES: dict[str, types.ModuleType] = {}
_LAWS: dict[tuple[type, int], tuple[Any, ...]] = {}
_CORE: dict[tuple[str, int, bool], Callable[..., None]] = {}
_LAW_FUNCTIONS: Final = ("init", "command", "update", "park")


# numba's compiler flag ``noalias`` (what it sets for the bodies of its own parallel loops)
# marks a function's array arguments as not overlapping, so that LLVM vectorises loops that
# write one argument and read another without run-time overlap checks. numba offers it to
# its parfors only; this maps it to a decorator option for the law functions, whose
# arguments (the work array, the parameter buffer, the state) never overlap.
if not hasattr(_nb_cpu.CPUTargetOptions, "noalias"):
    _nb_cpu.CPUTargetOptions.noalias = _TargetOptions.Mapping("noalias")

# numba's inliner copies a callee's IR with one memo, not one per block: the same code, a
# compile of the core about a fifth shorter (stratoship.engine.numba_inline)
numba_inline.apply()
# and finds the variables' liveness on bit sets: the same live maps, about a fifth of the
# core's compile less (stratoship.engine.numba_liveness)
numba_liveness.apply()


class KernelError(ValueError):
    """A law's kernel cannot be built or compiled; the message says which law and why."""


def cache_dir() -> Path:
    """Where the generated modules live.

    ``$STRATOSHIP_CACHE_DIR``, else ``$NUMBA_CACHE_DIR/stratoship-kernels``, else
    ``$XDG_CACHE_HOME/stratoship/kernels`` (``~/.cache/stratoship/kernels``); a temporary
    folder if none of these can be written.
    """
    candidates = []
    if os.environ.get("STRATOSHIP_CACHE_DIR"):
        candidates.append(Path(os.environ["STRATOSHIP_CACHE_DIR"]))
    if os.environ.get("NUMBA_CACHE_DIR"):
        candidates.append(Path(os.environ["NUMBA_CACHE_DIR"]) / "stratoship-kernels")
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    candidates.append(Path(xdg) / "stratoship" / "kernels")
    candidates.append(Path(tempfile.gettempdir()) / f"stratoship-kernels-{os.getuid()}")
    for folder in candidates:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(folder, os.W_OK | os.X_OK):
            return folder
    raise KernelError("no writable folder for the compiled kernels; set STRATOSHIP_CACHE_DIR")


#: The package's front end: modules and subpackages that no compiled function can reach
#: (they drive the engine; no kernel source imports them at module level, which a test
#: checks; a function-level import in plain Python is out of a compiled function's reach).
#: An edit to one of them leaves the kernel cache valid; an edit anywhere else recompiles.
FRONT_END: Final = frozenset(
    {
        "__init__.py",
        "__main__.py",
        "animate.py",
        "campaign",
        "cli.py",
        "csv_io.py",
        "envs",
        "export.py",
        "float_text.py",
        "metrics.py",
        "plots.py",
        "report",
        "result.py",
        "scenario.py",
        "simulate.py",
        "stepper.py",
        "study",
        "tuning",
        "uncertainty.py",
    }
)


def kernel_sources() -> list[Path]:
    """Every source file a compiled function can inline: the package less :data:`FRONT_END`."""
    return [
        path
        for path in sorted(_PACKAGE.rglob("*.py"))
        if path.relative_to(_PACKAGE).parts[0] not in FRONT_END
    ]


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """SHA-256 of :func:`kernel_sources` (and of numba's and Python's versions)."""
    h = hashlib.sha256()
    h.update(f"numba {numba.__version__} python {platform.python_version()}".encode())
    for path in kernel_sources():
        h.update(str(path.relative_to(_PACKAGE)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _source(name: str) -> str:
    """A module of the engine package as text, without its ``from __future__`` line."""
    text = (_PACKAGE / "engine" / name).read_text(encoding="utf-8")
    return "".join(
        line for line in text.splitlines(keepends=True) if not line.startswith("from __future__")
    )


def _module(stem: str, text: str, key: str) -> types.ModuleType:
    """Import the generated module ``text`` under a name that hashes it (written once)."""
    digest = hashlib.sha256((text + source_digest() + key).encode()).hexdigest()[:20]
    name = f"stratoship_{stem}_{digest}"
    with _LOCK:
        module = _MODULES.get(name) or sys.modules.get(name)
        if module is not None:
            _MODULES[name] = module
            return module
        path = cache_dir() / f"{name}.py"
        if not path.exists():
            _write_once(path, text)
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            raise KernelError(f"cannot import the generated module {str(path)!r}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except Exception as exc:
            del sys.modules[name]
            raise KernelError(
                f"the generated module {path.name} does not load: {type(exc).__name__}: {exc}"
            ) from None
        _MODULES[name] = module
        return module


def _write_once(path: Path, text: str) -> None:
    """Write ``path`` atomically unless it exists (its name is the hash of its content, so a
    second writer would write the same bytes; keeping the first keeps numba's cache valid)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        with contextlib.suppress(FileExistsError):
            os.link(tmp, path)
    except OSError as exc:
        raise KernelError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()


# ----------------------------------------------------------------- the law's functions


def law_signatures(L: int) -> dict[str, Any]:
    """The numba signatures of a law's four functions for ``L`` lanes."""
    from stratoship.control.base import N_STATE_ARRAYS

    lanes = nbt.UniTuple(nbt.int64, L)
    f1 = nbt.float64[::1]
    V = nbt.UniTuple(nbt.float64[::1], N_STATE_ARRAYS)
    T = nbt.UniTuple(nbt.float64[:, ::1], N_STATE_ARRAYS)
    i64, f8 = nbt.int64, nbt.float64
    return {
        "init": nbt.void(lanes, f1, i64, V, T, T, f1, f1),
        "command": nbt.void(lanes, f1, i64, f8, f8, V, T, T),
        "update": nbt.void(lanes, f1, i64, f8, V, T, T),
        "park": nbt.void(lanes, f1, i64, V, T, T),
    }


def function_types(L: int) -> dict[str, Any]:
    """The ``FunctionType`` of each law function for ``L`` lanes (what the core takes)."""
    return {key: nbt.FunctionType(sig) for key, sig in law_signatures(L).items()}


def _law_text(law: ControlLaw) -> tuple[str, str]:
    """The law module's source, and a key naming the law's own source file."""
    from stratoship.control.base import ScalarLaw
    from stratoship.control.registry import source_of

    cls = type(law)
    source = source_of(cls)  # a plugin's file; None for the package's own laws
    if source is None:
        imports = [f"from {cls.__module__} import {cls.__name__} as _LAW_CLASS"]
        key = ""
        if not cls.__module__.startswith("stratoship."):  # an installed plugin's module
            key = hashlib.sha256(Path(inspect.getfile(cls)).read_bytes()).hexdigest()
    else:
        imports = [
            "from stratoship.control.registry import plugin_law as _plugin_law",
            f"_LAW_CLASS = _plugin_law({str(source)!r}, {cls.__name__!r})",
        ]
        key = hashlib.sha256(Path(source).read_bytes()).hexdigest()
    lines = [
        f'"""Generated by stratoship.engine.codegen: the compiled functions of law {law.name!r}.',
        '"""',
        "",
        "from __future__ import annotations",
        "",
        "import importlib",
        "",
        "from numba import njit",
        "",
        *imports,
    ]
    if isinstance(law, ScalarLaw):
        lines += [
            _source("adapter.py"),
            "USER_COMMAND = _LAW_CLASS.command",
            "if _LAW_CLASS.init is not None:",
            "    USER_INIT = _LAW_CLASS.init",
            f"FORCE_OUTPUT = {law.mapping == 'force'!r}",
            "_init, _command, _update, _park = init_lane, command_lanes, update_lanes, park_lane",
        ]
    else:
        lines += [
            "_LAW_MODULE = importlib.import_module(_LAW_CLASS.lanes_module())",
            "_init = _LAW_MODULE.init_lane",
            "_command = _LAW_MODULE.command_lanes",
            "_update = _LAW_MODULE.update_lanes",
            "_park = _LAW_MODULE.park_lane",
        ]
    lines += [
        "",
        "",
        '@njit(cache=True, error_model="numpy", noalias=True)',
        "def law_init(lanes, W, n, V, T, S, x0, eta_d):",
        "    _init(lanes, W, n, V, T, S, x0, eta_d)",
        "",
        "",
        '@njit(cache=True, error_model="numpy", noalias=True)',
        "def law_command(lanes, W, k, t, dt, V, T, S):",
        "    _command(lanes, W, k, t, dt, V, T, S)",
        "",
        "",
        '@njit(cache=True, error_model="numpy", noalias=True)',
        "def law_update(lanes, W, k, dt, V, T, S):",
        "    _update(lanes, W, k, dt, V, T, S)",
        "",
        "",
        '@njit(cache=True, error_model="numpy", noalias=True)',
        "def law_park(lanes, W, n, V, T, S):",
        "    _park(lanes, W, n, V, T, S)",
        "",
        "",
        "# the same without numba's reference counting, for a law that allocates nothing",
        "# per sample: no atomic increment and decrement of every array it touches per call",
        '@njit(cache=True, error_model="numpy", noalias=True, _nrt=False)',
        "def law_command_borrowed(lanes, W, k, t, dt, V, T, S):",
        "    _command(lanes, W, k, t, dt, V, T, S)",
        "",
        "",
        '@njit(cache=True, error_model="numpy", noalias=True, _nrt=False)',
        "def law_update_borrowed(lanes, W, k, dt, V, T, S):",
        "    _update(lanes, W, k, dt, V, T, S)",
        "",
        "",
        '@njit(cache=True, error_model="numpy", noalias=True, _nrt=False)',
        "def law_park_borrowed(lanes, W, n, V, T, S):",
        "    _park(lanes, W, n, V, T, S)",
        "",
        "",
        "from stratoship.engine.kernel import stepper_command as _stepper_command  # noqa: E402",
        "",
        "",
        '@njit(cache=True, error_model="numpy")',
        "def law_stepper(k, t, x, carried, ref_tab, p_hat, rho, aero_kind, aero_c, aero_table,",
        "                tau_max, tracking, dt, mapping, V, T, W, S, tau):",
        "    _stepper_command((0,), k, t, x, carried, ref_tab, p_hat, rho, aero_kind, aero_c,",
        "                     aero_table, tau_max, tracking, dt, mapping, _command, _update, V,",
        "                     T, W, S, tau)",
        "",
    ]
    return "\n".join(lines), key


def _law_module(law: ControlLaw) -> types.ModuleType:
    text, source_key = _law_text(law)
    slug = re.sub(r"[^a-z0-9]+", "_", law.name.lower()).strip("_") or "law"
    return _module(f"law_{slug}", text, source_key)


def is_compiled(law: ControlLaw, core: str, L: int, *, lean: bool = False) -> bool:
    """True if the law's functions and the core's ``core`` for ``L`` lanes (``lean``: the
    lean core) are in the cache (their compile markers exist) or loaded in this process."""
    return law_is_compiled(law, L) and core_is_compiled(core, L, lean=lean)


def law_is_compiled(law: ControlLaw, L: int) -> bool:
    """True if the law's functions for ``L`` lanes are in the cache or loaded."""
    if (type(law), L) in _LAWS:
        return True
    return Path(str(_law_module(law).__file__)).with_suffix(f".law-{L}.compiled").exists()


def core_is_compiled(core: str, L: int, *, lean: bool = False) -> bool:
    """True if the core's function ``core`` for ``L`` lanes is in the cache or loaded."""
    if (core, L, lean) in _CORE:
        return True
    return Path(str(core_module(L, lean).__file__)).with_suffix(f".{core}.compiled").exists()


def law_stepper(law: ControlLaw) -> Any:
    """The law's own controller step for one lane (:func:`stratoship.engine.kernel.stepper_command`
    with the law's functions bound): what :class:`stratoship.Stepper` calls."""
    return _law_module(law).law_stepper


def law_functions(law: ControlLaw, L: int) -> tuple[Any, Any, Any, Any]:
    """The law's four compiled functions for ``L`` lanes: ``(init, command, update, park)``.

    Raises
    ------
    KernelError
        If the law's code does not compile (the message names the law and numba's reason).
    """
    key = (type(law), L)
    found = _LAWS.get(key)
    if found is not None:
        return found
    module = _law_module(law)
    sigs = law_signatures(L)
    fns = []
    with _LOCK, announce_compile(module, f"law-{L}", f"the {law.name!r} law ({_lanes(L)})"):
        for name in _LAW_FUNCTIONS:
            # borrowed arrays (no reference counting) where the law allocates nothing per
            # call: at one lane the counting of every array cost more than the law itself
            candidates = [f"law_{name}"] if name == "init" else [f"law_{name}_borrowed",
                                                                 f"law_{name}"]  # fmt: skip
            for i, attr in enumerate(candidates):
                fn = getattr(module, attr)
                try:
                    fn.compile(sigs[name].args)
                except Exception as exc:
                    if i + 1 < len(candidates):
                        continue
                    message = " ".join(str(exc).split())[:400]
                    raise KernelError(
                        f"law {law.name!r}: its {name} function does not compile for {L} "
                        f"lane(s): {type(exc).__name__}: {message}"
                    ) from None
                fns.append(fn)
                break
    found = (fns[0], fns[1], fns[2], fns[3])
    _LAWS[key] = found
    return found


class _BoundFunction(nbt.WrapperAddressProtocol):
    """A law function as a first-class function value whose address is looked up once.

    numba unboxes a dispatcher passed as a ``FunctionType`` argument by looking up its
    compiled code on every call (measured: about 0.5 ms for a law's four functions, more
    than a lane group's sample), so :meth:`Batch.advance` in pieces of one sample was
    dominated by it. This object hands numba the address of the same compiled function's
    C wrapper, taken once: the same code runs (the same bits), called through its wrapper.
    """

    def __init__(self, fn: Any, ftype: Any) -> None:
        from numba.experimental.function_type import _get_wrapper_address

        self._fn = fn  # keeps the compiled code alive
        self._sig = ftype.signature
        self._addr = int(_get_wrapper_address(fn, self._sig))

    def __wrapper_address__(self) -> int:
        return self._addr

    def signature(self) -> Any:
        return self._sig


_BOUND: dict[tuple[type, int], tuple[Any, ...]] = {}


def bound_law_functions(law: ControlLaw, L: int) -> tuple[Any, Any, Any, Any]:
    """:func:`law_functions` as first-class function values with their addresses taken once
    (what :meth:`stratoship.engine.Batch.advance` passes to the core)."""
    key = (type(law), L)
    found = _BOUND.get(key)
    if found is None:
        ft = function_types(L)
        fns = law_functions(law, L)
        found = tuple(_BoundFunction(fn, ft[name]) for fn, name in zip(fns, _LAW_FUNCTIONS,
                                                                       strict=True))  # fmt: skip
        _BOUND[key] = found
    return found[0], found[1], found[2], found[3]


def _lanes(L: int) -> str:
    return f"{L} lane{'s' if L != 1 else ''}"


# ----------------------------------------------------------------- the core


#: What a lean core fixes: each line of :func:`stratoship.engine.kernel.run_groups_serial`
#: and the constant it becomes (numba prunes the branches on a constant before it inlines
#: what they call: a lean core has no wind and no actuator code, and the default
#: aerodynamics only; it compiles in about half the time of a full one).
_LEAN_SWITCHES: Final = (
    ("    wind_on = signals.wind_on\n", "False"),
    ("    turb_on = signals.turb_on\n", "False"),
    ("    field_on = signals.field_on\n", "False"),
    ("    act_on = act.on\n", "False"),
    ("    aero_kind = model.aero_kind\n", "AERO_DEFAULT"),
)
#: The line of each core function that takes the lane count from its ``lanes``; a core
#: generated for ``L`` lanes has the constant instead, so the branches on it are pruned too.
_LANES_LINE: Final = "    L = len(lanes)\n"


def core_text(L: int, lean: bool) -> str:
    """The text of the core (:mod:`stratoship.engine.kernel`) generated for ``L`` lanes.

    The lane count is a constant; a ``lean`` core also has the switches of
    :data:`_LEAN_SWITCHES` constant: the core of a batch with no wind, no actuators and the
    default aerodynamics (the paper's scenario), the same code less what such a batch never
    runs.

    Raises
    ------
    KernelError
        If kernel.py no longer has one of the lines this rewrites (exactly once, for a
        switch).
    """
    text = _source("kernel.py")
    if _LANES_LINE not in text:
        raise KernelError(f"kernel.py has no line {_LANES_LINE.strip()!r} to fix the lanes in")
    text = text.replace(_LANES_LINE, f"    L = {int(L)}  # this core's lane count\n")
    if lean:
        for line, constant in _LEAN_SWITCHES:
            if text.count(line) != 1:
                raise KernelError(
                    f"kernel.py has {text.count(line)} lines {line.strip()!r}, not one"
                )
            name = line.split("=")[0].strip()
            text = text.replace(line, f"    {name} = {constant}  # a lean core\n")
    kind = "lean" if lean else "full"
    return (
        f'"""Generated by stratoship.engine.codegen: stratoship/engine/kernel.py, {kind}, '
        f'{_lanes(L)}."""\n\nfrom __future__ import annotations\n' + text
    )


def core_module(L: int, lean: bool = False) -> types.ModuleType:
    """The shared core for ``L`` lanes (:func:`core_text`), under a name that hashes it."""
    return _module(f"core_{'lean' if lean else 'full'}_{int(L)}", core_text(L, lean), "")


def core_function(
    name: str, L: int, args: tuple[Any, ...], *, lean: bool = False
) -> Callable[..., None]:
    """The core's function ``name`` compiled for the types of ``args`` (``L`` lanes).

    The law functions among ``args`` are typed as ``FunctionType`` (or are those types: the
    core compiles before the law's functions exist), so one compiled core serves every law.
    ``lean``: the lean core (:func:`core_text`), for a batch with no wind, no actuators and
    the default aerodynamics. Returns the compiled entry point (call it with ``args``).
    """
    found = _CORE.get((name, L, lean))
    if found is not None:
        return found
    module = core_module(L, lean)
    fn = getattr(module, name)
    ft = function_types(L)
    arg_types = []
    for value in args:
        if isinstance(value, numba.core.registry.CPUDispatcher):
            kind = value.py_func.__name__.removeprefix("law_").removesuffix("_borrowed")
            arg_types.append(ft[kind])
        elif isinstance(value, _BoundFunction):
            arg_types.append(nbt.FunctionType(value.signature()))
        elif isinstance(value, nbt.FunctionType):  # a law function's type, not the function
            arg_types.append(value)
        else:
            arg_types.append(numba.typeof(value))
    sig = tuple(arg_types)
    label = f"the engine's {'lean ' if lean else ''}core ({_lanes(L)})"
    with _LOCK, announce_compile(module, name, label):
        fn.compile(sig)
    entry = fn.overloads[sig].entry_point
    _CORE[(name, L, lean)] = entry
    return entry  # type: ignore[no-any-return]


# ----------------------------------------------------------------- compile notice

_announced: set[str] = set()
_NOTICE = (
    "stratoship: compiling the engine once (the first use of a law or lane count: one to a "
    "few minutes); later runs load it from the cache"
)
_noticed = False


@contextlib.contextmanager
def announce_compile(module: types.ModuleType, variant: str, label: str) -> Iterator[None]:
    """Say on stderr, once per process, that the engine compiles now.

    A marker file next to the module records that the variant ``variant`` was compiled
    (and so is in numba's cache); without it the first use says so, one line on stderr
    (:data:`COMPILE_NOTICE`), whatever compiles after it in the same process;
    ``STRATOSHIP_COMPILE_NOTICE=0`` silences it. ``label`` names what compiles (not printed).
    """
    global _noticed
    marker = Path(str(module.__file__)).with_suffix(f".{variant}.compiled")
    key = f"{module.__name__}.{variant}"
    if key in _announced or marker.exists():
        yield
        return
    _announced.add(key)
    if not _noticed and os.environ.get("STRATOSHIP_COMPILE_NOTICE", "1") != "0":
        _noticed = True
        print(_NOTICE, file=sys.stderr, flush=True)
    yield
    with contextlib.suppress(OSError):
        marker.touch()


#: The one line printed on stderr when a process compiles (tests filter it).
COMPILE_NOTICE: Final = _NOTICE


# ----------------------------------------------------------------- compiling in parallel


def compile_elsewhere(
    law: ControlLaw, core: str | None, L: int, *, lean: bool = False
) -> subprocess.Popen[bytes] | None:
    """Compile the law's functions and the core's ``core`` for ``L`` lanes (``lean``: the lean
    core; ``core`` None: the law's functions only) in another process.

    A batch that needs two lane counts the cache does not hold yet (a batch's full groups
    and its leftover runs: a first ``simulate --runs 100``) compiles one here and the other
    in a second process at the same time, on another core; when it gets to the second, the
    other process has put it in the cache. A batch of one lane count compiles its core here
    while another process compiles the law's functions. Returns the process, or None if the
    law cannot be rebuilt there (a class the registry does not know) or no process can be
    started.
    """
    from stratoship.control.registry import INPUT_LAWS, law_names, source_of

    cls = type(law)
    known = law.name in INPUT_LAWS or law.name in law_names()
    if not known or cls is not _registered(law.name):
        return None
    source = source_of(cls)
    cmd = [sys.executable, "-m", "stratoship.engine.precompile", law.name, core or "none",
           str(L)]  # fmt: skip
    if not lean:
        cmd.append("--full")
    if source is not None:
        cmd += ["--plugin", str(source)]
    try:
        return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        return None


def _registered(name: str) -> type:
    from stratoship.control.registry import law_class

    return law_class(name)
