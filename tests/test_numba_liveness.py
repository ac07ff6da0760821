"""numba's liveness on bit sets (stratoship.engine.numba_liveness) against numba's own."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numba import njit
from numba.core import analysis, ir_utils
from numba.core.controlflow import CFGraph

import stratoship.engine.codegen  # noqa: F401  (applies it on import, before any kernel)
from stratoship.engine import numba_liveness

_ORIGINAL: Callable[..., dict[int, set[str]]] = analysis.compute_live_map.__stratoship_original__  # type: ignore[attr-defined]


def _random_graph(rng: np.random.Generator) -> tuple[CFGraph, dict[int, int], Any, Any]:
    """A random control-flow graph with loops, a dead block or two, and use/def sets."""
    n = int(rng.integers(1, 40))
    labels = [int(x) for x in rng.permutation(1000)[:n]]
    cfg = CFGraph()
    for label in labels:
        cfg.add_node(label)
    for i, label in enumerate(labels):
        for _ in range(int(rng.integers(0, 3))):
            # mostly forward (a structured program), some back edges (loops)
            j = int(rng.integers(i, n)) if rng.random() < 0.75 else int(rng.integers(0, n))
            cfg.add_edge(label, labels[j])
    cfg.set_entry_point(labels[0])
    cfg.process()
    names = [f"v{k}" for k in range(int(rng.integers(1, 60)))]

    def pick() -> set[str]:
        return {names[k] for k in rng.integers(0, len(names), int(rng.integers(0, 6)))}

    use = {label: pick() for label in labels}
    defs = {label: pick() - use[label] for label in labels}
    blocks = {label: object() for label in labels}
    return cfg, blocks, use, defs


def test_numba_runs_it_and_it_applies_once() -> None:
    assert numba_liveness.applied()
    assert numba_liveness.apply()  # idempotent
    assert ir_utils.compute_live_map is analysis.compute_live_map
    assert numba_liveness.numba_source_sha() == numba_liveness._NUMBA_SOURCE_SHA


@pytest.mark.parametrize("seed", range(4))
def test_the_live_maps_equal_numbas_on_random_graphs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    nontrivial = 0
    for _ in range(150):
        cfg, blocks, use, defs = _random_graph(rng)
        expected = _ORIGINAL(cfg, blocks, use, defs)
        got = numba_liveness.compute_live_map(cfg, blocks, use, defs)
        assert list(got) == list(expected)  # every block, in the blocks' order
        assert got == expected
        nontrivial += sum(got[label] != use[label] for label in blocks)
    assert nontrivial > 50  # liveness was pushed back, not just the uses returned


def test_the_live_maps_equal_numbas_on_a_real_compile(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []

    def both(cfg: Any, blocks: Any, use: Any, defs: Any) -> dict[int, set[str]]:
        expected = _ORIGINAL(cfg, blocks, use, defs)
        got = numba_liveness.compute_live_map(cfg, blocks, use, defs)
        assert list(got) == list(expected)
        assert got == expected
        calls.append(len(blocks))
        return got

    monkeypatch.setattr(analysis, "compute_live_map", both)
    monkeypatch.setattr(ir_utils, "compute_live_map", both)

    @njit(inline="always")
    def leaf(x: float, k: int) -> float:
        y = x
        for i in range(k):
            if y > 1.0:
                y = 0.5 * y - i
            elif y < -1.0:
                y = -0.25 * y + i
            else:
                y = y * y + 0.1
        return y

    @njit
    def caller(a: np.ndarray) -> float:
        acc = 0.0
        for i in range(a.size):
            acc += leaf(a[i], i % 4) if i % 3 else leaf(-a[i], 2)
            while acc > 10.0:
                acc -= 3.0
        return acc

    a = np.random.default_rng(3).standard_normal(11) * 3.0
    expected = 0.0
    for i in range(a.size):
        x, k = (a[i], i % 4) if i % 3 else (-a[i], 2)
        y = x
        for j in range(k):
            y = 0.5 * y - j if y > 1.0 else (-0.25 * y + j if y < -1.0 else y * y + 0.1)
        expected += y
        while expected > 10.0:
            expected -= 3.0
    assert caller(a) == expected
    assert len(calls) > 5
    assert max(calls) > 10
