"""numba's variable liveness computed on bit sets: the same live maps, a shorter compile.

numba finds, for every block of a function's IR, the variables alive at its entry
(``numba.core.analysis.compute_live_map``): first the variables defined or used on some
path into each block ("reaching"), then the live ones pushed backwards through the
predecessors, each a fix point over Python sets. The post-processor asks for it after
every rewrite, inlining and legalisation, on the caller and on every inlined callee. On our
core (some 1,000 blocks and 10,000 variables once its helpers are inlined) most blocks are
reached by most variables, so each pass unions sets of thousands of strings per block: the
reaching sets alone were about 5 s of a 28 s compile of the sixteen-lane lean core
(measured on 2 cores, cProfile: ``def_reach``, 1,817 passes).

:func:`compute_live_map` computes the same two fix points with each set an ``int`` used as
a bit set (bit ``i`` for the ``i``-th variable met), where a union is one machine-word loop
in C, and returns the live map as numba's sets. Both fix points are the least solutions of
monotone equations (a block's reaching set holds what it defines or uses and what its
predecessors' hold; a block's live set what it uses and what is live at a successor,
reaches it and is not defined in it), so any order of evaluation gives the same sets: the
live map is equal, set for set, and with it the IR, the code and the results. Only the
compile is shorter. (Set iteration order is not part of that result: numba's variable names
are strings, whose hashes change with every process.)

:func:`apply` installs it where numba calls it (``numba.core.analysis`` and
``numba.core.ir_utils``), and only where numba's function is the text this was checked
against (numba 0.68's): with any other text numba is left as it is and :func:`applied`
says so. tests/test_numba_liveness.py holds it equal to numba's own on random control-flow
graphs and on the compile of real functions.
"""

from __future__ import annotations

import hashlib
import inspect
import threading
from collections.abc import Callable, Iterable, Mapping
from typing import Any, Final

import numpy as np

__all__ = ["applied", "apply", "compute_live_map"]

# sha256 of numba 0.68's ``inspect.getsource(numba.core.analysis.compute_live_map)``
_NUMBA_SOURCE_SHA: Final = "713c4c094977e93b7ade48a478eb9b94168786ad9b440906b8e95b7fc0487a2a"
_MARK: Final = "__stratoship_bit_sets__"
_LOCK = threading.Lock()


def compute_live_map(
    cfg: Any, blocks: Mapping[int, Any], var_use_map: Mapping[int, set[str]],
    var_def_map: Mapping[int, set[str]],
) -> dict[int, set[str]]:  # fmt: skip
    """The variables alive at the entry of each block, as numba's ``compute_live_map``.

    Parameters
    ----------
    cfg : numba.core.controlflow.CFGraph
        The blocks' control-flow graph.
    blocks : mapping of int to numba.core.ir.Block
        The function's blocks, by label; the result has their labels, in this order.
    var_use_map, var_def_map : mapping of int to set of str
        Per block, the variables it uses before defining them, and those it defines
        (``numba.core.analysis.compute_use_defs``).

    Returns
    -------
    dict of int to set of str
        Per block label, the live variables at its entry.
    """
    topo_order = cfg.topo_order()
    index: dict[str, int] = {}
    names: list[str] = []

    def bits(variables: Iterable[str]) -> int:
        mask = 0
        for name in variables:
            i = index.get(name)
            if i is None:
                i = index[name] = len(names)
                names.append(name)
            mask |= 1 << i
        return mask

    use: dict[int, int] = {}
    defs: dict[int, int] = {}

    def use_of(label: int) -> int:
        if label not in use:
            use[label] = bits(var_use_map[label])
        return use[label]

    def defs_of(label: int) -> int:
        if label not in defs:
            defs[label] = bits(var_def_map[label])
        return defs[label]

    # reaching: what is defined or used on some path into a block, the block included
    reach: dict[int, int] = {}
    changed = True
    while changed:
        changed = False
        for label in topo_order:
            mine = reach.get(label, 0) | defs_of(label) | use_of(label)
            if mine != reach.get(label, 0):
                reach[label] = mine
                changed = True
            for successor, _ in cfg.successors(label):
                theirs = reach.get(successor, 0)
                if mine & ~theirs:
                    reach[successor] = theirs | mine
                    changed = True

    # live: pushed backwards, where it reaches the predecessor and is not defined there
    live = {label: use_of(label) for label in blocks}
    changed = True
    while changed:
        changed = False
        for label in reversed(topo_order):
            here = live[label]
            for predecessor, _ in cfg.predecessors(label):
                there = live[predecessor]
                more = here & reach.get(predecessor, 0) & ~defs_of(predecessor) & ~there
                if more:
                    live[predecessor] = there | more
                    changed = True
                    if predecessor == label:
                        here = live[label]

    width = (len(names) + 7) // 8
    table = np.array(names, dtype=object)
    out: dict[int, set[str]] = {}
    for label in blocks:
        mask = live[label]
        if mask == use[label]:
            out[label] = set(var_use_map[label])
            continue
        flags = np.unpackbits(np.frombuffer(mask.to_bytes(width, "little"), dtype=np.uint8),
                              bitorder="little")  # fmt: skip
        out[label] = set(table[np.flatnonzero(flags)].tolist())
    return out


def numba_source_sha() -> str | None:
    """sha256 of numba's own ``compute_live_map`` source, or None if it cannot be read."""
    from numba.core import analysis

    original = getattr(analysis.compute_live_map, "__stratoship_original__", None)
    function = original or analysis.compute_live_map
    try:
        source = inspect.getsource(function)
    except (OSError, TypeError):
        return None
    return hashlib.sha256(source.encode()).hexdigest()


def applied() -> bool:
    """True if numba computes liveness with :func:`compute_live_map` (:func:`apply` took)."""
    from numba.core import analysis

    return bool(getattr(analysis.compute_live_map, _MARK, False))


def apply() -> bool:
    """Install :func:`compute_live_map` in ``numba.core.analysis`` and ``numba.core.ir_utils``.

    Idempotent and thread-safe. Returns :func:`applied`: False (numba untouched) where
    numba's function is not the text this was checked against, or cannot be read.
    """
    from numba.core import analysis, ir_utils

    with _LOCK:
        if applied():
            return True
        if numba_source_sha() != _NUMBA_SOURCE_SHA:
            return False
        original = analysis.compute_live_map
        if getattr(ir_utils, "compute_live_map", None) is not original:
            return False
        patched: Callable[..., dict[int, set[str]]] = _marked(original)
        analysis.compute_live_map = patched
        ir_utils.compute_live_map = patched  # type: ignore[attr-defined]
        return True


def _marked(original: Callable[..., Any]) -> Callable[..., dict[int, set[str]]]:
    def live_map(
        cfg: Any, blocks: Mapping[int, Any], var_use_map: Mapping[int, set[str]],
        var_def_map: Mapping[int, set[str]],
    ) -> dict[int, set[str]]:  # fmt: skip
        return compute_live_map(cfg, blocks, var_use_map, var_def_map)

    live_map.__doc__ = compute_live_map.__doc__
    setattr(live_map, _MARK, True)
    live_map.__stratoship_original__ = original  # type: ignore[attr-defined]
    return live_map
