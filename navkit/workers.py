"""Run a stage's tasks in this process or in a pool of worker processes (label and eval share it).

A stage gives a module-level ``initializer`` (it loads the scene, the model, the planner into
the process's own state) and a module-level ``function`` of one task. With ``workers <= 1``
both run here, in order; otherwise ``workers`` processes are *spawned* (a fork would copy
Open3D's and torch's thread pools in an undefined state), each initialised once and limited
to one torch thread, since the workers share the cores.
"""

from __future__ import annotations

import multiprocessing
from contextlib import contextmanager
from typing import Callable, Iterable, Iterator


def _start(initializer: Callable, initargs: tuple, threads: int | None) -> None:
    if threads is not None:
        import torch

        torch.set_num_threads(threads)
    initializer(*initargs)


@contextmanager
def task_results(function: Callable, tasks: Iterable, *, workers: int, initializer: Callable,
                 initargs: tuple = (), ordered: bool = True) -> Iterator[Iterator]:
    """``with task_results(...) as results:`` iterates ``function(task)`` over ``tasks``.

    ``ordered`` keeps the tasks' order (label commits trials in order); otherwise results
    come as workers finish (eval records each episode as it ends). The pool is closed and
    joined on normal exit, and terminated when the caller stops early (an error, Ctrl-C).

    >>> with task_results(abs, [-2, 3], workers=1, initializer=lambda: None) as results:
    ...     list(results)
    [2, 3]
    """
    if workers <= 1:
        _start(initializer, initargs, None)
        yield map(function, tasks)
        return
    pool = multiprocessing.get_context("spawn").Pool(int(workers), initializer=_start,
                                                     initargs=(initializer, tuple(initargs), 1))
    try:
        yield (pool.imap if ordered else pool.imap_unordered)(function, tasks, chunksize=1)
    except BaseException:
        pool.terminate()
        pool.join()
        raise
    pool.close()
    pool.join()
