"""The first use compiles once and says so in one line; the next process loads the cache."""

from __future__ import annotations

import ast
import inspect
import pickle
import subprocess
from pathlib import Path
from typing import Any

import pytest

import stratoship
from conftest import FIRST_USE_CMD, FirstUse
from stratoship.engine.codegen import COMPILE_NOTICE, FRONT_END, kernel_sources


def test_a_fresh_cache_compiles_once_with_one_notice_then_loads(first_use: FirstUse) -> None:
    """The first process (started before the tests, conftest.FirstUse) compiled, saying so
    in one line; a second one loads the cache, silently, to the same bytes."""
    first = first_use.first()
    assert first.returncode == 0, first.stderr
    assert first.stderr.splitlines() == [COMPILE_NOTICE]
    second = subprocess.run([*FIRST_USE_CMD, str(first_use.out / "b")], capture_output=True,
                            text=True, env=first_use.env, timeout=300)  # fmt: skip
    assert second.returncode == 0, second.stderr
    assert second.stderr == ""
    a, b = (first_use.out / name / "runs.csv" for name in ("a", "b"))
    assert a.read_bytes() == b.read_bytes()


def _cached_signatures(
    first_use: FirstUse, dispatcher: Any, monkeypatch: pytest.MonkeyPatch
) -> list[tuple[Any, ...]]:
    """The argument types of every compiled version of ``dispatcher`` in the first use's
    numba cache (numba's index file: a version, then the pickled (stamp, overloads))."""
    from numba.core import config
    from numba.core.caching import UserProvidedCacheLocator

    index = Path(dispatcher._cache._cache_file._index_path)
    root = first_use.env.get("NUMBA_CACHE_DIR")
    if root is not None:  # where numba puts this function's files under that cache
        monkeypatch.setattr(config, "CACHE_DIR", root)
        source = inspect.getfile(dispatcher.py_func)
        locator = UserProvidedCacheLocator.from_function(dispatcher.py_func, source)
        index = Path(locator.get_cache_path()) / index.name
    with index.open("rb") as f:
        pickle.load(f)
        _, overloads = pickle.loads(f.read())
    return [key[0] for key in overloads]


def test_the_helper_compiled_the_cores_callees_in_the_types_the_core_passes(
    first_use: FirstUse, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``kernel.compile_callees``, which the first use's helper runs so that the core's
    compile finds them in the cache, compiles the types the core passes: had the core
    passed others, the first use's cache would hold a second version of one of them."""
    from numba import types

    from stratoship.engine.lanes import p_square_update
    from stratoship.model.airship import mass_matrix, mass_matrix_inverse

    assert first_use.first().returncode == 0
    vector = types.Array(types.float64, 1, "C")
    signatures = {f: _cached_signatures(first_use, f, monkeypatch)
                  for f in (mass_matrix, mass_matrix_inverse, p_square_update)}  # fmt: skip
    assert signatures[mass_matrix] == [(vector,)]
    assert signatures[mass_matrix_inverse] == [(vector,)]
    assert signatures[p_square_update] == [(vector, types.int64, types.float64)]


def _imported_modules(path: Path, package: Path) -> set[str]:
    """The stratoship modules that ``path`` imports at module level (what a compiled
    function's globals can come from), as dotted names; ``if TYPE_CHECKING:`` blocks are
    not run."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()

    def module_level(body: list[ast.stmt]) -> list[ast.stmt]:
        out: list[ast.stmt] = []
        for node in body:
            if isinstance(node, ast.If):
                if "TYPE_CHECKING" not in ast.unparse(node.test):
                    out += module_level(node.body) + module_level(node.orelse)
            elif isinstance(node, ast.Try):
                out += module_level(node.body)
                for handler in node.handlers:
                    out += module_level(handler.body)
            else:
                out.append(node)
        return out

    for node in module_level(tree.body):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module is not None:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return {n for n in names if n.split(".")[0] == "stratoship"}


def test_no_kernel_source_imports_the_front_end() -> None:
    """An edit to the front end keeps the kernel cache; so no kernel source may reach it."""
    package = Path(stratoship.__file__).resolve().parent
    sources = kernel_sources()
    assert package / "engine" / "kernel.py" in sources
    assert package / "cli.py" not in sources
    for path in sources:
        for name in _imported_modules(path, package):
            head = name.split(".")[1] if "." in name else ""
            assert head not in {f.removesuffix(".py") for f in FRONT_END}, (
                f"{path.relative_to(package)} imports the front-end module {name}"
            )
