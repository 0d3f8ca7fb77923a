"""Dask execution of sweeps and Monte Carlo samples (no home-made process pools).

``map_chunks(func, chunks)`` evaluates ``func(chunk)`` for every chunk with Dask and
returns the results in order. Vectorise inside a chunk; chunks, never single
samples, are the Dask tasks.

Where the chunks run, first match wins:

1. ``client=``: a ``dask.distributed.Client`` (a cluster, local or remote);
2. ``address=``: the address of a running ``dask.distributed`` scheduler;
3. ``scheduler=``: ``"threads"``, ``"processes"``, ``"sync"`` or an address;
4. the :func:`dask_session` open in this context (``overactuated reproduce`` opens
   one from ``--scheduler`` / ``--workers``);
5. the environment variable ``OVERACTUATED_DASK_ADDRESS``;
6. Dask's local threaded scheduler (numpy and LAPACK release the GIL).

Results do not depend on the scheduler or the number of workers: ``seed=`` gives
chunk ``i`` the generator of the ``i``-th child of ``numpy.random.SeedSequence(seed)``
(:func:`chunk_rng`), tied to the chunk's index and never to the worker that runs
it. A :class:`ChunkStore` makes a long run resumable: every finished chunk is
written as one Parquet file by the task that computed it, and a rerun with
``resume=True`` reads those instead of recomputing them, so an interrupted run
loses at most the chunks that were in flight.
"""

from __future__ import annotations

import json
import os
import sys
import uuid
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, describe
from ..validation import as_integer

#: The names of Dask's local schedulers that ``scheduler=`` accepts.
LOCAL_SCHEDULERS = ("threads", "processes", "sync")
#: Environment variable naming a ``dask.distributed`` scheduler to use by default.
ADDRESS_VARIABLE = "OVERACTUATED_DASK_ADDRESS"
#: Seconds a local run must last before Dask's progress bar shows.
PROGRESS_AFTER_S = 1.0
#: How long to wait for a ``dask.distributed`` scheduler to answer.
CONNECT_TIMEOUT = "10s"


@dataclass(frozen=True)
class ChunkStore:
    """A folder holding one Parquet file per finished chunk of a :func:`map_chunks` run.

    Parameters
    ----------
    path : str or Path
        The folder (created when needed). The tasks write into it, so a cluster's
        workers must see it: the same machine, or a shared file system.
    resume : bool
        Reuse the chunk files of an earlier run of the same work (same function,
        chunks and seed; checked by a Dask token recorded in ``manifest.json``).
        Without it, or when the work differs, old chunk files are deleted first.

    Notes
    -----
    With a store, ``func`` must return a dict of named numeric or boolean arrays
    (or scalars), which is what Parquet holds; each field is one list column of a
    one-row table, its shape and dtype kept in the schema metadata. Results come
    back as dicts of numpy arrays whether computed or read.

    Examples
    --------
    >>> import tempfile
    >>> store = ChunkStore(tempfile.mkdtemp(), resume=True)
    >>> parts = map_chunks(lambda c: {"sum": c.sum()}, [np.arange(3), np.arange(4)],
    ...                    store=store)
    >>> [int(p["sum"]) for p in parts]
    [3, 6]
    >>> sorted(p.name for p in Path(store.path).glob("chunk-*.parquet"))
    ['chunk-000000.parquet', 'chunk-000001.parquet']
    """

    path: Path
    resume: bool = False

    def __post_init__(self):
        if not isinstance(self.path, (str, os.PathLike)):
            raise InputError(f"ChunkStore path must be a folder path; got {describe(self.path)}")
        # absolute, so that worker processes with another working directory find it
        object.__setattr__(self, "path", Path(self.path).absolute())

    def chunk_path(self, index: int) -> Path:
        """File of chunk ``index``."""
        return self.path / f"chunk-{index:06d}.parquet"

    def _prepare(self, token: str, count: int) -> dict[int, dict]:
        """Records of the finished chunks to reuse; clears the folder when not resuming."""
        self.path.mkdir(parents=True, exist_ok=True)
        for tmp in self.path.glob("chunk-*.tmp-*"):
            tmp.unlink(missing_ok=True)  # half-written by a task that died
        manifest = self.path / "manifest.json"
        same = False
        if self.resume and manifest.exists():
            try:
                same = json.loads(manifest.read_text()) == {"token": token, "chunks": count}
            except json.JSONDecodeError:
                same = False
        done = {}
        if same:
            for i in range(count):
                path = self.chunk_path(i)
                if path.exists():
                    try:
                        done[i] = read_record(path)
                    except (OSError, ValueError, KeyError):  # not a whole chunk: recompute it
                        path.unlink()
        else:
            for old in self.path.glob("chunk-*.parquet"):
                old.unlink()
            manifest.write_text(json.dumps({"token": token, "chunks": count}))
        return done


@dataclass(frozen=True)
class DaskSession:
    """Where :func:`map_chunks` runs inside a :func:`dask_session` block.

    Attributes
    ----------
    scheduler : str or None
        A local scheduler name, or None when ``client`` is used.
    client : dask.distributed.Client or None
        The cluster's client.
    progress : bool
        Whether long runs show a progress bar.
    description : str
        One line for logs, e.g. ``"LocalCluster, 2 workers on 127.0.0.1"``.

    Examples
    --------
    >>> with dask_session("threads", progress=True) as session:
    ...     print(session.scheduler, session.client, session.progress)
    threads None True
    """

    scheduler: str | None
    client: object | None
    progress: bool
    description: str


_SESSION: ContextVar[DaskSession | None] = ContextVar("overactuated_dask_session", default=None)


def chunk_rng(seed: int, index: int) -> np.random.Generator:
    """The random generator of chunk ``index`` of a run seeded with ``seed``.

    It is the generator of the ``index``-th child of ``numpy.random.SeedSequence(seed)``
    (``SeedSequence(seed).spawn(n)[index]`` for any ``n > index``): streams of
    different chunks are independent, and a chunk draws the same numbers whatever
    the scheduler, the worker or the number of chunks after it.

    Parameters
    ----------
    seed : int
        The run's seed (non-negative).
    index : int
        The chunk's index (non-negative).

    Returns
    -------
    numpy.random.Generator

    Examples
    --------
    >>> a = chunk_rng(7, 2).standard_normal(3)
    >>> b = np.random.default_rng(np.random.SeedSequence(7).spawn(5)[2]).standard_normal(3)
    >>> bool(np.all(a == b))
    True
    """
    seed, index = as_integer("seed", seed), as_integer("index", index)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def _check_scheduler(scheduler) -> str:
    if not isinstance(scheduler, str) or not (scheduler in LOCAL_SCHEDULERS or ":" in scheduler):
        raise InputError(f"scheduler must be one of {list(LOCAL_SCHEDULERS)} or the address of a "
                         f"Dask scheduler such as 'tcp://127.0.0.1:8786'; got {describe(scheduler)}")
    return scheduler


def _connect(address: str):
    from dask.distributed import Client

    try:
        return Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except OSError as exc:
        raise InputError(f"scheduler address {address!r}: no Dask scheduler answered ({exc})") from exc


def local_cluster(workers: int):
    """A ``dask.distributed.LocalCluster`` of ``workers`` single-threaded processes on loopback.

    Every port it opens (scheduler, workers, the scheduler's HTTP routes) is a free
    one on 127.0.0.1; no dashboard. Close it (or use it in a ``with``) when done.

    Parameters
    ----------
    workers : int
        Number of worker processes.

    Returns
    -------
    dask.distributed.LocalCluster

    Examples
    --------
    >>> from dask.distributed import Client
    >>> with local_cluster(1) as cluster, Client(cluster, set_as_default=False) as client:
    ...     print(map_chunks(lambda c: 2 * c, [1, 2], client=client))
    [2, 4]
    """
    from dask.distributed import LocalCluster

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                        scheduler_port=0, dashboard_address="127.0.0.1:0",
                        scheduler_kwargs={"dashboard": False})


@contextmanager
def dask_session(scheduler: str | None = None, *, workers: int | None = None, client=None,
                 progress: bool = False) -> Iterator[DaskSession]:
    """Run every :func:`map_chunks` call inside the block on one Dask scheduler.

    Parameters
    ----------
    scheduler : str, optional
        ``"threads"``, ``"processes"``, ``"sync"`` or the address of a running
        ``dask.distributed`` scheduler. Default: ``OVERACTUATED_DASK_ADDRESS`` if
        set, else ``"threads"``.
    workers : int, optional
        Start a ``LocalCluster`` of this many single-threaded worker processes on
        127.0.0.1 for the block (closed at its end). Excludes ``scheduler`` and
        ``client``.
    client : dask.distributed.Client, optional
        Use this client (not closed at the end).
    progress : bool
        Show progress bars: Dask's for the local schedulers (after
        ``PROGRESS_AFTER_S`` seconds), ``distributed.progress`` for a cluster.

    Yields
    ------
    DaskSession

    Examples
    --------
    >>> with dask_session("sync") as session:
    ...     print(session.description, map_chunks(sum, [[1, 2], [3]]))
    local sync scheduler [3, 3]
    """
    given = [n for n, v in (("scheduler", scheduler), ("workers", workers), ("client", client))
             if v is not None]
    if len(given) > 1:
        raise InputError(f"give at most one of scheduler, workers and client; got {given}")
    owned = []
    try:
        if client is not None:
            session = DaskSession(None, client, bool(progress), f"Dask cluster {client.scheduler.address}")
        elif workers is not None:
            workers = as_integer("workers", workers, minimum=1)
            from dask.distributed import Client

            cluster = local_cluster(workers)
            owned.append(cluster)
            owned.append(Client(cluster, set_as_default=False))
            session = DaskSession(None, owned[-1], bool(progress),
                                  f"LocalCluster, {workers} workers on 127.0.0.1")
        else:
            scheduler = _check_scheduler(scheduler or os.environ.get(ADDRESS_VARIABLE) or "threads")
            if scheduler in LOCAL_SCHEDULERS:
                session = DaskSession(scheduler, None, bool(progress), f"local {scheduler} scheduler")
            else:
                owned.append(_connect(scheduler))
                session = DaskSession(None, owned[-1], bool(progress), f"Dask cluster {scheduler}")
        token = _SESSION.set(session)
        try:
            yield session
        finally:
            _SESSION.reset(token)
    finally:
        for obj in reversed(owned):
            obj.close()


def current_session() -> DaskSession | None:
    """The :class:`DaskSession` open in this context, or None.

    Examples
    --------
    >>> current_session() is None
    True
    >>> with dask_session("sync"):
    ...     print(current_session().description)
    local sync scheduler
    """
    return _SESSION.get()


def _as_record(out) -> dict[str, np.ndarray]:
    if not isinstance(out, dict):
        raise InputError(f"with a store, func must return a dict of named arrays; got {describe(out)}")
    record = {}
    for key, value in out.items():
        arr = np.asarray(value)
        if not isinstance(key, str) or arr.dtype.kind not in "biuf":
            raise InputError(f"with a store, func must return str keys and bool/int/float arrays; "
                             f"got {key!r}: {describe(arr)}")
        record[key] = arr
    return record


def write_record(path: Path, record: dict[str, np.ndarray]) -> None:
    """Write a dict of arrays as a one-row Parquet table, atomically (temp file, then rename).

    Parameters
    ----------
    path : Path
        The Parquet file to write (replaced if it exists).
    record : dict of str to ndarray
        Named numeric or boolean arrays (or scalars); shapes and dtypes are kept in
        the table's metadata.

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "r.parquet"
    >>> write_record(path, {"n": np.int64(3), "x": np.eye(2)})
    >>> back = read_record(path)
    >>> int(back["n"]), back["x"].shape
    (3, (2, 2))
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    meta = {k: {"shape": list(v.shape), "dtype": v.dtype.str} for k, v in record.items()}
    table = pa.table({k: pa.array([v.ravel()]) for k, v in record.items()},
                     metadata={"overactuated": json.dumps(meta)})
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex}")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def read_record(path: Path) -> dict[str, np.ndarray]:
    """Read back what :func:`write_record` wrote (same keys, shapes and dtypes).

    Parameters
    ----------
    path : Path
        A file written by :func:`write_record`.

    Returns
    -------
    dict of str to ndarray

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "r.parquet"
    >>> write_record(path, {"ok": np.array([True, False])})
    >>> read_record(path)["ok"]
    array([ True, False])
    """
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    meta = json.loads(table.schema.metadata[b"overactuated"])
    out = {}
    for key, m in meta.items():
        flat = table.column(key).combine_chunks().values.to_numpy(zero_copy_only=False)
        out[key] = flat.astype(np.dtype(m["dtype"])).reshape(m["shape"])
    return out


def _run_chunk(func, chunk, index, seed, path):
    out = func(chunk) if seed is None else func(chunk, chunk_rng(seed, index))
    if path is None:
        return out
    record = _as_record(out)
    write_record(path, record)
    return record


def _token(func, chunks, seed) -> str:
    import dask
    from dask.base import tokenize

    try:
        with dask.config.set({"tokenize.ensure-deterministic": True}):
            return tokenize(func, chunks, seed)
    except RuntimeError as exc:
        raise InputError("with a store, func and chunks must have a deterministic Dask token "
                         f"(numbers, arrays, tuples, dataclasses, module-level functions): {exc}") from exc


def map_chunks(func: Callable, chunks: Iterable, *, address: str | None = None,
               scheduler: str | None = None, client=None, seed: int | None = None,
               store: ChunkStore | None = None, progress: bool | None = None) -> list:
    """Evaluate ``func`` on each chunk with Dask and return the results in order.

    Parameters
    ----------
    func : callable
        ``func(chunk)``, or ``func(chunk, rng)`` when ``seed`` is given. It must
        be picklable (module level) for the process and cluster schedulers.
    chunks : iterable
        The tasks' inputs, one per Dask task.
    address, scheduler, client
        Where to run (see the module docstring for the order of precedence).
    seed : int, optional
        Pass chunk ``i`` the generator :func:`chunk_rng` ``(seed, i)``.
    store : ChunkStore, optional
        Write each finished chunk to this folder; with ``store.resume`` reuse the
        chunks an earlier run of the same work finished.
    progress : bool, optional
        Show a progress bar; default: the session's setting (off outside one).

    Returns
    -------
    list
        ``func``'s results in the order of ``chunks`` (dicts of arrays with a store).

    Examples
    --------
    >>> map_chunks(lambda c: int(np.sum(c)), [np.arange(3), np.arange(10)])
    [3, 45]
    >>> draws = map_chunks(lambda n, rng: rng.random(n), [2, 3], seed=1, scheduler="sync")
    >>> bool(np.all(draws[1] == chunk_rng(1, 1).random(3)))
    True
    """
    import dask

    chunks = list(chunks)
    session = _SESSION.get()
    if progress is None:
        progress = bool(session and session.progress)
    if store is not None and not isinstance(store, ChunkStore):
        raise InputError(f"store must be a ChunkStore; got {describe(store)}")
    if client is None and address is None and scheduler is not None:
        if _check_scheduler(scheduler) not in LOCAL_SCHEDULERS:
            address = scheduler
    elif client is None and address is None and session is not None:
        client, scheduler = session.client, session.scheduler
    elif client is None and address is None:
        address = os.environ.get(ADDRESS_VARIABLE)
    done = {}
    if store is not None:
        done = store._prepare(_token(func, chunks, seed), len(chunks))
        if done and progress:
            print(f"resuming: {len(done)} of {len(chunks)} chunks already in {store.path}",
                  file=sys.stderr, flush=True)
    pending = [i for i in range(len(chunks)) if i not in done]
    args = ([func] * len(pending), [chunks[i] for i in pending], pending, [seed] * len(pending),
            [None if store is None else store.chunk_path(i) for i in pending])
    owned = None
    if client is None and address:
        client = owned = _connect(address)
    try:
        if client is not None:
            # keys named after func: distributed's progress bar and dashboard group by them
            run_id = uuid.uuid4().hex[:8]
            keys = [f"{getattr(func, '__name__', 'chunk')}-{run_id}-{i}" for i in pending]
            futures = client.map(_run_chunk, *args, key=keys)
            if progress:
                from dask.distributed import progress as cluster_progress

                cluster_progress(futures, scheduler=client.scheduler.address)
            values = client.gather(futures)
        else:
            from dask.diagnostics import ProgressBar
            from threadpoolctl import threadpool_limits

            # one BLAS thread per task: the scheduler already runs one task per core
            with threadpool_limits(1 if scheduler in (None, "threads") else None), \
                    (ProgressBar(minimum=PROGRESS_AFTER_S) if progress else _nothing()):
                run = dask.delayed(_run_chunk, pure=False)
                values = dask.compute(*map(run, *args), scheduler=scheduler or "threads")
    finally:
        if owned is not None:
            owned.close()
    done.update(zip(pending, values))
    return [done[i] for i in range(len(chunks))]


@contextmanager
def _nothing():
    yield
