"""The large row-wise GEOS and numpy calls of a render, run on several cores.

GEOS (through shapely's vectorised functions) and numpy release the GIL inside their loops,
so one call over many rows runs on several cores once its rows are cut into blocks, a block
per task. The blocks depend only on the rows, their number and size (never on the number
of threads), and their results are joined in order, so a render's output is the same to the
byte with one thread or many.

What is never handed to a thread: a call on prepared geometries (GEOS builds a prepared
geometry's index on first use, and two threads doing so at once corrupt it), and the first
query of a tree (GEOS builds the tree on first query): `query` makes that one first.

How many threads: the VECILLUS_THREADS environment variable, else the CPUs this process may
run on, at most MAX_THREADS. A batch (`vecillus build`) runs one thread per worker process,
the batch itself spreading over the CPUs.
"""

from __future__ import annotations

import os
import threading
from _queue import SimpleQueue
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, Generic, TypeVar

import numpy as np
import shapely

from vecillus.errors import VecillusError

if TYPE_CHECKING:
    from numpy.typing import NDArray

    Floats = NDArray[np.float64]
    Ints = NDArray[np.int64]
    Geoms = NDArray[np.object_]  # (as vecillus.geom's, which imports this module)

MAX_THREADS = 4  # the default's ceiling: beyond it memory bandwidth, not cores, bounds the calls
MIN_COST = 20_000  # GEOS coordinates under which a call is not cut (the hand-offs would cost more)
BLOCKS = 8  # blocks a call of more is cut into, whatever the thread count
QUERY_COST = 4.0  # the cost of one geometry's tree query (a triangle's coordinates)
ROW_COST = 25.0  # an overlay's cost for each row beyond its coordinates' (a snap-rounded
# difference of two triangles takes as long as a coverage union of some 25 coordinates)
ENV = "VECILLUS_THREADS"

_T = TypeVar("_T")
_count: int | None = None  # set_threads' number, else None: from the environment and the CPUs
_pool: _Pool | None = None
_local = threading.local()  # .inside: this thread is one of the pool's, running a task


def threads() -> int:
    """The number of threads a render's large calls run on (see the module's text)."""
    if _count is not None:
        return _count
    text = os.environ.get(ENV, "").strip()
    if text:
        try:
            n = int(text)
        except ValueError:
            n = 0
        if n < 1:
            raise VecillusError(f"{ENV}={text!r}", "the number of threads must be a whole number of at least 1")
        return n
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, MAX_THREADS))


def set_threads(n: int | None) -> None:
    """Use `n` threads from now on in this process (None: back to the environment and CPUs)."""
    global _count
    if n is not None and n < 1:
        raise VecillusError(f"threads={n}", "the number of threads must be at least 1")
    _count = n


def blocks(cost: Floats) -> list[slice]:
    """The blocks of rows a call is cut into, by each row's `cost` (its GEOS coordinates, or
    1 a row): one block under MIN_COST in all, else BLOCKS of about equal cost."""
    total = float(cost.sum())
    n = len(cost)
    if total < MIN_COST or n < 2:
        return [slice(0, n)]
    edges = np.concatenate([[0], np.searchsorted(np.cumsum(cost), total * np.arange(1, BLOCKS) / BLOCKS), [n]])
    edges = edges[np.concatenate([[True], edges[1:] != edges[:-1]])]  # (non-decreasing: no empty block)
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def row_cost(args: Sequence[Any]) -> Floats:
    """Per row of a call: the GEOS coordinates of its geometry arguments as long as the first
    (over every column of a 2D one), plus ROW_COST (an overlay's cost for the row itself)."""
    n = len(args[0])
    cost = np.full(n, ROW_COST)
    for a in args:
        if n and isinstance(a, np.ndarray) and a.dtype == object and a.ndim and len(a) == n:
            cost += shapely.get_num_coordinates(a).reshape(n, -1).sum(axis=1)
    return cost


def run(tasks: Sequence[Callable[[], _T]]) -> list[_T]:
    """Every task called, on the pool's threads when there are several; results in order."""
    return list(each(tasks))


def each(tasks: Sequence[Callable[[], _T]]) -> Iterator[_T]:
    """The tasks' results in order, as they come: no more tasks are under way at a time than
    there are threads, so a caller that stops early (a limit passed) leaves the rest undone.
    A task of the pool's own runs its tasks itself (its threads may all be waiting)."""
    if len(tasks) <= 1 or threads() == 1 or getattr(_local, "inside", False):
        for t in tasks:
            yield t()
        return
    pool = _the_pool()
    ahead: deque[_Job[_T]] = deque()
    rest = iter(tasks)
    try:
        for t in rest:
            ahead.append(pool.submit(t))
            if len(ahead) >= pool.size:
                break
        while ahead:
            out = ahead.popleft().result()
            for t in rest:
                ahead.append(pool.submit(t))
                break
            yield out
    finally:
        for job in ahead:  # stopped early, or a task raised: what has not started is dropped,
            job.cancel()  # and what has is waited for (no task outlives the caller's arrays)
        for job in ahead:
            job.wait()


def aside(fn: Callable[[], _T], worth: bool = True) -> Callable[[], _T]:
    """Start `fn()` beside what the caller does next: on a thread of the pool, when there are
    several and it is `worth` it (else now). Returns the call that waits for it and gives its
    result (or raises what it raised)."""
    if not worth or threads() == 1 or getattr(_local, "inside", False):
        job: _Job[_T] = _Job(fn)
        job.run()
        return job.result
    return _the_pool().submit(fn).result


def rows(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """fn(*args, **kwargs) for a function that works row by row, cut into blocks of rows.

    Every argument that is an array as long as the first is cut the same way; the others
    (scalars, one geometry) go whole to every block. The blocks' results are joined in
    order: an array, or a tuple of arrays."""
    n = len(args[0])
    if n < 2:
        return fn(*args, **kwargs)
    cuts = blocks(row_cost(args))
    if len(cuts) == 1:
        return fn(*args, **kwargs)

    def block(s: slice) -> Callable[[], Any]:
        part = [a[s] if isinstance(a, np.ndarray) and a.ndim and len(a) == n else a for a in args]
        return lambda: fn(*part, **kwargs)

    got = run([block(s) for s in cuts])
    if isinstance(got[0], tuple):
        return tuple(np.concatenate(col) for col in zip(*got))
    return np.concatenate(got)


def query(tree: shapely.STRtree, geoms: Geoms, predicate: str | None = None) -> tuple[Ints, Ints]:
    """tree.query(geoms, predicate) as (input index, tree index), in the same order, the
    input cut into blocks of rows (after one query here, which builds the tree)."""
    cuts = blocks(np.full(len(geoms), QUERY_COST))
    if len(cuts) == 1:
        i, j = tree.query(geoms, predicate=predicate)
        return i, j
    tree.query(geoms[:1])

    def block(s: slice) -> Callable[[], Any]:
        return lambda: tree.query(geoms[s], predicate=predicate)

    got = run([block(s) for s in cuts])
    i = np.concatenate([g[0] + s.start for g, s in zip(got, cuts)])
    j = np.concatenate([g[1] for g in got])
    return i, j


class _Job(Generic[_T]):
    """One task: run once, by a thread of the pool or by the caller, unless cancelled first."""

    def __init__(self, fn: Callable[[], _T]) -> None:
        self.fn = fn
        self.done = threading.Event()
        self.state = "waiting"  # then "running" or "cancelled"
        self.lock = threading.Lock()
        self.value: Any = None
        self.error: BaseException | None = None

    def run(self) -> None:
        with self.lock:
            if self.state != "waiting":
                return
            self.state = "running"
        try:
            self.value = self.fn()
        except BaseException as e:  # given to whoever asks for the result
            self.error = e
        finally:
            self.fn = None  # type: ignore[assignment]  # (what it holds is freed with it)
            self.done.set()

    def cancel(self) -> None:
        with self.lock:
            if self.state == "waiting":
                self.state = "cancelled"
                self.done.set()

    def wait(self) -> None:
        self.done.wait()

    def result(self) -> _T:
        self.done.wait()
        if self.error is not None:
            raise self.error
        out: _T = self.value
        return out


class _Pool:
    """`size` daemon threads taking jobs from one queue (concurrent.futures would import
    logging, some 10 ms of a render's start-up)."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.jobs: SimpleQueue[_Job[Any] | None] = SimpleQueue()
        for k in range(size):
            threading.Thread(target=self._work, name=f"vecillus-{k}", daemon=True).start()

    def submit(self, fn: Callable[[], _T]) -> _Job[_T]:
        job = _Job(fn)
        self.jobs.put(job)
        return job

    def close(self) -> None:
        for _ in range(self.size):
            self.jobs.put(None)

    def _work(self) -> None:
        _local.inside = True
        while True:
            job = self.jobs.get()
            if job is None:
                return
            job.run()


def _the_pool() -> _Pool:
    """The pool, made on first use (again after a fork: a child has none of the threads)."""
    global _pool
    n = threads()
    if _pool is None or _pool.size != n:
        if _pool is not None:
            _pool.close()
        _pool = _Pool(n)
    return _pool


def _forget_pool() -> None:
    global _pool
    _pool = None


os.register_at_fork(after_in_child=_forget_pool)
