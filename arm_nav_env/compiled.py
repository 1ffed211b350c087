"""How the compiled kernels are cached and run: a cache folder that works on any installation, and
batched kernels split over threads.

numba writes its cache next to the source (``__pycache__``), else under
``NUMBA_CACHE_DIR``, else in the user's cache folder; where none is writable
(a read-only site-packages and home, as in some containers) decorating a
``cache=True`` function fails. Imported before any kernel is defined, this
module then points numba at a folder in the system's temporary directory.
"""

from __future__ import annotations

import functools
import os
import tempfile
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numba


def _writable(folder: Path) -> bool:
    try:
        os.makedirs(folder, exist_ok=True)  # the test numba itself makes
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def cache_folder() -> str | None:
    """The folder numba should cache in when neither the source tree nor ``NUMBA_CACHE_DIR`` serves, else None."""
    if numba.config.CACHE_DIR or _writable(Path(__file__).parent / "__pycache__"):
        return None
    user = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    if _writable(Path(user) / "numba"):
        return None
    return os.path.join(
        tempfile.gettempdir(), f"arm-nav-env-numba-{os.getuid() if hasattr(os, 'getuid') else 0}"
    )


_fallback = cache_folder()
if _fallback is not None:
    numba.config.CACHE_DIR = _fallback


INLINED: dict[str, Any] = {"cache": True, "forceinline": True, "_nrt": False, "no_cfunc_wrapper": True}
"""``numba.njit`` options of a scalar function that compiled kernels call per row: typed and compiled once
(numba's ``inline="always"`` would type it again at every call site), then inlined by LLVM into each caller
(``forceinline``), with its array arguments left unreference-counted (``_nrt=False``: such a function must
not allocate). A call that is not inlined costs more than most of these functions' arithmetic: each array
argument is reference-counted atomically, and a step's row made a dozen such calls."""


KERNEL_ONLY: dict[str, Any] = {**INLINED, "no_cpython_wrapper": True}
""":data:`INLINED` for a function that only compiled code calls: it gets no CPython wrapper (generating one
for each of a kernel's per-row functions was a tenth of the cold start). Calling such a function from Python
crashes the interpreter, so only private helpers of compiled kernels take it."""


def lazy_vectorize(signatures: list[str], **options: Any) -> Callable[[Callable[..., Any]], Any]:
    """``numba.vectorize(signatures, **options)`` compiled at the first call, not at import: a program that
    never broadcasts a function pays nothing for it (with an empty cache, compiling every ufunc at import
    took seconds)."""
    return _lazy(lambda function: numba.vectorize(signatures, **options)(function))


def lazy_guvectorize(
    signatures: list[str], layout: str, **options: Any
) -> Callable[[Callable[..., Any]], Any]:
    """``numba.guvectorize(signatures, layout, **options)`` compiled at the first call (:func:`lazy_vectorize`)."""
    return _lazy(lambda function: numba.guvectorize(signatures, layout, **options)(function))


_LAZY_UFUNCS: list[Callable[[], Any]] = []


def compile_lazy_ufuncs() -> int:
    """Compile (or load from the cache) every lazy ufunc of the imported modules now; how many.
    ``tools/mutate_kernels.py`` fills a cache so with numba's JIT on, then runs with it off."""
    for compile_now in _LAZY_UFUNCS:
        compile_now()
    return len(_LAZY_UFUNCS)


def _lazy(build: Callable[[Callable[..., Any]], Any]) -> Callable[[Callable[..., Any]], Any]:
    def decorate(function: Callable[..., Any]) -> Any:
        compiled: Any = None

        def compile_now() -> Any:
            nonlocal compiled
            if compiled is None:
                compiled = build(function)
            return compiled

        @functools.wraps(function)
        def call(*args: Any, **kwargs: Any) -> Any:
            return (compiled or compile_now())(*args, **kwargs)

        _LAZY_UFUNCS.append(compile_now)
        return call

    return decorate


PARALLEL_MIN_ROWS = 1024
"""Batches smaller than this run on the calling thread (below it a thread's hand-off costs more than it saves)."""

_pool: ThreadPoolExecutor | None = None
_pool_pid = 0


def use_threads(rows: int, threads: int | None = None) -> bool:
    """Whether a batch of ``rows`` is split over ``threads`` threads (default ``numba.get_num_threads()``)
    by :func:`run_rows`."""
    return rows >= PARALLEL_MIN_ROWS and (numba.get_num_threads() if threads is None else threads) > 1


def row_kernel(body: Callable[..., Any]) -> Any:
    """``body``, a loop ``for i in range(start, stop)`` over a batch's rows whose last two arguments are
    ``start, stop``, compiled once, releasing the GIL (``nogil``) so that :func:`run_rows` can run
    disjoint row ranges of one call on several threads.

    One compiled function serves small batches and large ones: a ``parallel=True`` twin would cost a
    second, slower compilation of every kernel on a program's first large batch.
    """
    if numba.config.DISABLE_JIT:  # the Python function (mutation testing runs it so)
        return body
    return numba.njit(cache=True, nogil=True)(body)


def run_rows(kernel: Any, rows: int, *args: Any, threads: int | None = None) -> list[Any]:
    """``kernel(*args, start, stop)`` over ``rows`` rows: one call on this thread, or (:func:`use_threads`)
    one contiguous range per thread of ``threads`` (at most ``NUMBA_NUM_THREADS``; default
    ``numba.get_num_threads()``, which ``numba.set_num_threads`` sets), this thread taking the first. Each
    row is computed the same either way, so the results are bit-identical. Returns each range's result, in
    row order."""
    if not use_threads(rows, threads):
        return [kernel(*args, 0, rows)]
    global _pool, _pool_pid
    if threads is None:
        threads = numba.get_num_threads()  # at most NUMBA_NUM_THREADS, the pool's size with this thread
    # A forked child inherits the pool but not its threads (work given to it would never run): it makes its own.
    if _pool is None or _pool_pid != os.getpid():
        _pool = ThreadPoolExecutor(
            max_workers=numba.config.NUMBA_NUM_THREADS - 1, thread_name_prefix="arm-nav-rows"
        )
        _pool_pid = os.getpid()
    bounds = [rows * k // threads for k in range(threads + 1)]
    others = [_pool.submit(kernel, *args, bounds[k], bounds[k + 1]) for k in range(1, threads)]
    first = kernel(*args, bounds[0], bounds[1])
    return [first, *(future.result() for future in others)]
