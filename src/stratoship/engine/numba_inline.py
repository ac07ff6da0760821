"""numba's ``inline="always"`` with the callee's IR copied once per call site, not per block.

numba inlines a function marked ``inline="always"`` by deep-copying the callee's IR
(``numba.core.inline_closurecall.InlineWorker.inline_ir``) block by block, each block
with a fresh ``copy.deepcopy`` memo. Every variable of a block refers to the function's
scope, which lists every variable of the function, so each block's copy copies the whole
scope again: the cost grows as blocks times variables. Our core inlines a few thousand
statements at some 250 call sites, and this copying was a quarter of its compile time
(measured on 2 cores: 23.5 s of 93 s at one lane, 9.1 s with one memo; docs/model.md).

:func:`apply` makes the copy use one memo for all the blocks of a copy, so the scope is
copied once and shared by the copied blocks, as it is shared by the blocks of the
function it came from. The inliner then renames every variable of the callee into the
caller's scope, so the caller's IR, the compiled code and the results are the same; only
the compile is shorter. The change is made to numba's own source text, and only where
that text is the one this was written against (numba 0.68's): with any other text numba
is left as it is, and :func:`applied` says so (a test holds it applied on the numba that
CI installs, so a numba that changed the text is noticed).
"""

from __future__ import annotations

import inspect
import textwrap
import threading
from typing import Final

__all__ = ["applied", "apply"]

_OLD: Final = "new_block = copy.deepcopy(the_ir.blocks[block_label])"
_NEW: Final = "new_block = copy.deepcopy(the_ir.blocks[block_label], memo)"
_START: Final = "kernel_copy.blocks = {}\n"
_MARK: Final = "__stratoship_one_memo__"
_LOCK = threading.Lock()


def applied() -> bool:
    """True if numba's inliner copies a callee's IR with one memo (:func:`apply` took)."""
    from numba.core.inline_closurecall import InlineWorker

    return bool(getattr(InlineWorker.inline_ir, _MARK, False))


def apply() -> bool:
    """Patch ``InlineWorker.inline_ir`` to copy a callee's blocks with one memo.

    Idempotent and thread-safe. Returns :func:`applied`: False (numba untouched) where
    numba's source is not the text expected, or cannot be read.
    """
    from numba.core import inline_closurecall

    worker = inline_closurecall.InlineWorker
    with _LOCK:
        if applied():
            return True
        try:
            source = textwrap.dedent(inspect.getsource(worker.inline_ir))
        except (OSError, TypeError):
            return False
        if source.count(_OLD) != 1 or source.count(_START) != 1:
            return False
        indent = source[: source.index(_OLD)].rsplit("\n", 1)[1]  # the loop body's
        copy_indent = indent[:-4]  # the loop's own (four spaces less)
        source = source.replace(_OLD, _NEW).replace(_START, f"{_START}{copy_indent}memo = {{}}\n")
        namespace: dict[str, object] = {}
        try:
            code = compile(source, "<stratoship.engine.numba_inline: inline_ir>", "exec")
            exec(code, inline_closurecall.__dict__, namespace)
        except SyntaxError:
            return False
        patched = namespace.get("inline_ir")
        if not callable(patched):
            return False
        setattr(patched, _MARK, True)
        worker.inline_ir = patched  # type: ignore[method-assign]
        return True
