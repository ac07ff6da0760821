"""numba's ``inline="always"`` with the callee's IR copied once per call site, or not at all.

numba inlines a function marked ``inline="always"`` (``numba.core.inline_closurecall``:
``InlineWorker.inline_function``, then ``inline_ir``) by building the callee's IR from its
bytecode, then deep-copying it twice: once to mutate (it is renamed into the caller), once
"unmutated" to return. Two changes, both made to numba's own source text:

* *One memo per copy.* ``inline_ir`` copied the IR block by block, each block with a fresh
  ``copy.deepcopy`` memo. Every variable of a block refers to the function's scope, which
  lists every variable of the function, so each block's copy copied the whole scope again:
  the cost grew as blocks times variables (on our core, which inlines a few thousand
  statements at some 250 call sites, a quarter of its compile: 23.5 s of 93 s at one lane,
  9.1 s with one memo; docs/model.md). One memo for all the blocks of a copy copies the
  scope once, shared by the copied blocks as it is by the blocks it came from.
* *No copy of a fresh IR.* ``inline_function`` builds the callee's IR anew for every call
  site and hands it to ``inline_ir``, so nothing else holds it, and its one caller (the
  ``InlineInlinables`` pass) drops the "unmutated" copy it returns. For that path neither
  copy is made (``inline_ir`` returns None in the copy's place); the other caller of
  ``inline_ir`` (the overload inliner, whose IR is cached and shared) copies as before.
  This was 2.7 s of a 25 s compile of the sixteen-lane lean core (2 cores).

The inliner then renames every variable of the callee into the caller's scope, so the
caller's IR and the compiled code are the same: the lean core's LLVM IR is byte for byte
the one numba writes unpatched (compared, ``PYTHONHASHSEED=0``). Only the compile is shorter.
Each change is made only where numba's text is the one this was written against (numba
0.68's): with any other text numba is left as it is, and :func:`applied` says so (a test
holds it applied on the numba that CI installs, so a numba that changed the text is
noticed).
"""

from __future__ import annotations

import inspect
import textwrap
import threading
from collections.abc import Callable
from typing import Any, Final

__all__ = ["applied", "apply"]

# one memo per copy (inline_ir)
_OLD: Final = "new_block = copy.deepcopy(the_ir.blocks[block_label])"
_NEW: Final = "new_block = copy.deepcopy(the_ir.blocks[block_label], memo)"
_START: Final = "kernel_copy.blocks = {}\n"
# no copy of a fresh IR (inline_ir, and inline_function saying that it is fresh)
_SIGNATURE: Final = "arg_typs=None):"
_COPY: Final = "callee_ir = copy_ir(callee_ir)\n"
_FRESH_COPY: Final = "callee_ir = callee_ir if _fresh else copy_ir(callee_ir)\n"
_ORIGINAL: Final = "callee_ir_original = copy_ir(callee_ir)\n"
_FRESH_ORIGINAL: Final = "callee_ir_original = None if _fresh else copy_ir(callee_ir)\n"
_CALL: Final = "arg_typs=arg_typs)"
_MARK: Final = "__stratoship_one_memo__"
_LOCK = threading.Lock()


def applied() -> bool:
    """True if numba's inliner copies a callee's IR with one memo, and a fresh callee's not at
    all (:func:`apply` took)."""
    from numba.core.inline_closurecall import InlineWorker

    return bool(getattr(InlineWorker.inline_ir, _MARK, False)) and bool(
        getattr(InlineWorker.inline_function, _MARK, False)
    )


def apply() -> bool:
    """Patch ``InlineWorker.inline_ir`` and ``inline_function`` (module docstring).

    Idempotent and thread-safe. Returns :func:`applied`: False (numba untouched) where
    numba's source is not the text expected, or cannot be read.
    """
    from numba.core import inline_closurecall

    worker = inline_closurecall.InlineWorker
    with _LOCK:
        if applied():
            return True
        ir_source = _source(worker.inline_ir)
        call_source = _source(worker.inline_function)
        if ir_source is None or call_source is None:
            return False
        expected = (
            ir_source.count(_OLD) == 1
            and ir_source.count(_START) == 1
            and ir_source.count(_SIGNATURE) == 1
            and ir_source.count(_COPY) == 1
            and ir_source.count(_ORIGINAL) == 1
            and call_source.count(_CALL) == 1
            and "callee_ir = self.run_untyped_passes(function)" in call_source
        )
        if not expected:
            return False
        indent = ir_source[: ir_source.index(_OLD)].rsplit("\n", 1)[1]  # the loop body's
        copy_indent = indent[:-4]  # the loop's own (four spaces less)
        ir_source = (
            ir_source.replace(_OLD, _NEW)
            .replace(_START, f"{_START}{copy_indent}memo = {{}}\n")
            .replace(_SIGNATURE, "arg_typs=None, _fresh=False):")
            .replace(_COPY, _FRESH_COPY)
            .replace(_ORIGINAL, _FRESH_ORIGINAL)
        )
        call_source = call_source.replace(_CALL, "arg_typs=arg_typs, _fresh=True)")
        inline_ir = _compiled(ir_source, "inline_ir", inline_closurecall.__dict__)
        inline_function = _compiled(call_source, "inline_function", inline_closurecall.__dict__)
        if inline_ir is None or inline_function is None:
            return False
        worker.inline_ir = inline_ir  # type: ignore[method-assign]
        worker.inline_function = inline_function  # type: ignore[method-assign]
        return True


def _source(function: Callable[..., Any]) -> str | None:
    try:
        return textwrap.dedent(inspect.getsource(function))
    except (OSError, TypeError):
        return None


def _compiled(source: str, name: str, namespace: dict[str, Any]) -> Callable[..., Any] | None:
    """The function ``name`` defined by ``source`` in numba's module namespace, marked."""
    local: dict[str, object] = {}
    try:
        code = compile(source, f"<stratoship.engine.numba_inline: {name}>", "exec")
        exec(code, namespace, local)
    except SyntaxError:
        return None
    function = local.get(name)
    if not callable(function):
        return None
    setattr(function, _MARK, True)
    return function
