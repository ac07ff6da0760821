"""numba's inliner with one memo per copy of a callee, and no copy of a fresh one
(stratoship.engine.numba_inline)."""

from __future__ import annotations

import numpy as np
from numba import njit

import stratoship.engine.codegen  # noqa: F401  (applies it on import, before any kernel)
from stratoship.engine import numba_inline


@njit(inline="always")
def _leaf(x: float, flag: bool) -> float:
    y = x * 1.5 if flag else x - 2.0
    for _ in range(3):
        y = y * 0.5 + 1.0 if y > 0.0 else y + 3.0
    return y


@njit(inline="always")
def _middle(a: np.ndarray, n: int, flag: bool) -> float:
    acc = 0.0
    for i in range(n):
        acc += _leaf(a[i], flag) if i % 2 else _leaf(a[i] + 1.0, not flag)
    return acc


@njit
def _caller(a: np.ndarray) -> tuple[float, float, float]:
    # three call sites of the same inlined chain, as the core's RK4 stages
    return _middle(a, a.size, True), _middle(a, a.size - 1, False), _middle(a[::-1], 3, True)


def _leaf_py(x: float, flag: bool) -> float:
    y = x * 1.5 if flag else x - 2.0
    for _ in range(3):
        y = y * 0.5 + 1.0 if y > 0.0 else y + 3.0
    return y


def _middle_py(a: np.ndarray, n: int, flag: bool) -> float:
    acc = 0.0
    for i in range(n):
        acc += _leaf_py(a[i], flag) if i % 2 else _leaf_py(a[i] + 1.0, not flag)
    return acc


def test_the_engine_applies_it_and_it_applies_once() -> None:
    assert numba_inline.applied()
    assert numba_inline.apply()  # idempotent
    from numba.core.inline_closurecall import InlineWorker

    assert InlineWorker.inline_ir.__code__.co_filename.startswith("<stratoship.engine")
    assert InlineWorker.inline_function.__code__.co_filename.startswith("<stratoship.engine")


def test_inlined_code_computes_what_python_computes() -> None:
    a = np.random.default_rng(2).standard_normal(9) * 4.0
    expected = (_middle_py(a, 9, True), _middle_py(a, 8, False), _middle_py(a[::-1], 3, True))
    assert _caller(a) == expected  # the same operations: the same bits
