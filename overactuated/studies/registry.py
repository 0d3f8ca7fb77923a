"""Registry and runner of the studies behind ``overactuated reproduce``."""

from __future__ import annotations

import importlib
import json
import pkgutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .parallel import ChunkStore, dask_session


@dataclass
class StudyContext:
    """What a study gets: its output folder and whether to run a reduced version.

    ``quick=True`` runs fewer samples or smaller sizes (used by the tests); the
    README's numbers come from the full run. ``resume=True`` lets a study that
    stores its chunks (:meth:`chunk_store`) skip the ones an interrupted run finished.

    Parameters
    ----------
    name : str
        The study's name.
    out_dir : Path
        Its output folder (figures, ``results.json``, chunk files).
    quick : bool
        Run the reduced version.
    resume : bool
        Reuse the chunks an interrupted run finished.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> ctx = StudyContext("demo", Path(tempfile.mkdtemp()), quick=True)
    >>> ctx.figure_path("response").name
    'response.png'
    >>> ctx.chunk_store().resume
    False
    """

    name: str
    out_dir: Path
    quick: bool = False
    resume: bool = False

    def chunk_store(self, stem: str = "chunks") -> ChunkStore:
        """Folder ``STEM`` of this study for :func:`~overactuated.studies.parallel.map_chunks`'s
        finished chunks; it resumes an interrupted run when the study was started with
        ``resume`` (``overactuated reproduce --resume``)."""
        return ChunkStore(self.out_dir / stem, resume=self.resume)

    def figure_path(self, stem: str) -> Path:
        """Path of a PNG figure of this study (inside its folder)."""
        return self.out_dir / f"{stem}.png"

    def save_figure(self, fig, stem: str, *, dpi: int = 120) -> Path:
        """Save a matplotlib figure as ``STEM.png`` in this study's folder, close it, return the path."""
        import matplotlib.pyplot as plt

        path = self.figure_path(stem)
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        return path


@dataclass
class StudyResult:
    """A study's outcome: a markdown section, JSON-able numbers and figure paths.

    Parameters
    ----------
    title : str
        Heading of the study's section in ``report.md``.
    markdown : str
        The section's text (tables, findings).
    numbers : dict
        Every number the section quotes (written to ``results.json``).
    figures : list of Path
        PNG files in the study's folder, shown below the section.

    Examples
    --------
    >>> res = StudyResult("Demo", "The demo found a = 1 and b = 2.", {"a": 1, "b": 2})
    >>> res.numbers["b"], res.figures
    (2, [])
    """

    title: str
    markdown: str
    numbers: dict
    figures: list = field(default_factory=list)


@dataclass(frozen=True)
class StudyInfo:
    """A registered study: what ``overactuated list`` prints about it.

    Attributes
    ----------
    name : str
        The name ``overactuated reproduce NAME`` takes.
    title : str
        Its one-line description.
    func : callable
        ``func(ctx: StudyContext) -> StudyResult``.
    order : int
        Position in ``reproduce all`` (ties broken by name).
    seconds : float or None
        Expected wall time of the full run on a 2-core machine (None: not stated).

    Examples
    --------
    >>> info = next(s for s in catalogue() if s.name == "robustness-scale")
    >>> info.title.startswith("Morphing wing Patel-Toda"), info.seconds is not None
    (True, True)
    """

    name: str
    title: str
    func: Callable[[StudyContext], StudyResult]
    order: int
    seconds: float | None = None


_REGISTRY: dict[str, StudyInfo] = {}
_DISCOVERED = False


def study(name: str, title: str, *, order: int = 100, seconds: float | None = None):
    """Register ``func(ctx) -> StudyResult`` as the study ``name``.

    Parameters
    ----------
    name : str
        The study's command-line name.
    title : str
        One line saying what it reproduces (``overactuated list`` prints it).
    order : int
        Position in ``reproduce all``.
    seconds : float, optional
        Expected wall time of the full (not ``quick``) run on the project's
        2-core machine, as measured by ``reproduce``'s ``elapsed_s``.

    Examples
    --------
    >>> @study("example-study", "An example", order=999, seconds=0.1)
    ... def run(ctx):
    ...     return StudyResult("Example", "nothing to say", {})
    >>> catalogue()[-1].seconds
    0.1
    >>> _ = _REGISTRY.pop("example-study")
    """
    if seconds is not None and not (isinstance(seconds, (int, float)) and seconds >= 0):
        raise InputError(f"seconds must be a non-negative number or None; got {seconds!r}")

    def deco(func):
        if name in _REGISTRY and _REGISTRY[name].func is not func:
            raise RuntimeError(f"study {name!r} registered twice")
        _REGISTRY[name] = StudyInfo(name, title, func, order,
                                    None if seconds is None else float(seconds))
        return func
    return deco


def _discover() -> None:
    global _DISCOVERED
    if _DISCOVERED:
        return
    pkg = importlib.import_module(__package__)
    for info in pkgutil.iter_modules(pkg.__path__):
        if info.name not in {"registry"} and not info.name.startswith("_"):
            importlib.import_module(f"{__package__}.{info.name}")
    _DISCOVERED = True


def catalogue() -> list[StudyInfo]:
    """Every registered study, in the order ``reproduce all`` runs them.

    Examples
    --------
    >>> [s.name for s in catalogue()] == available()
    True
    """
    _discover()
    return sorted(_REGISTRY.values(), key=lambda s: (s.order, s.name))


def available() -> list[str]:
    """Names of all studies, in the order ``reproduce all`` runs them.

    Examples
    --------
    >>> names = available()
    >>> names[0], "robustness-scale" in names
    ('esa-2d', True)
    """
    return [s.name for s in catalogue()]


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        return float(obj) if np.isfinite(obj) else str(float(obj))
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, complex):
        return {"re": obj.real, "im": obj.imag}
    if isinstance(obj, np.complexfloating):
        return {"re": float(obj.real), "im": float(obj.imag)}
    return obj


def run_studies(names: list[str], out: Path, *, quick: bool = False, echo=print,
                scheduler: str | None = None, workers: int | None = None, client=None,
                resume: bool = False, progress: bool = False) -> dict:
    """Run the named studies (or all for ``["all"]``), writing into ``out``.

    Writes ``out/report.md`` with one section per study, and ``out/NAME/results.json``
    plus figures per study.

    Parameters
    ----------
    names : list of str
        Study names (:func:`available`), or ``["all"]``.
    out : str or Path
        Output folder (created).
    quick : bool
        Run the reduced versions (the test suite's mode).
    echo : callable
        Receives the progress lines (``print`` by default).
    scheduler, workers, client
        Where the studies' Dask chunks run
        (:func:`~overactuated.studies.parallel.dask_session`; one cluster serves all
        the studies): a scheduler name or address, a LocalCluster of ``workers``
        processes, or a ``dask.distributed.Client``.
    resume : bool
        Studies that store their chunks skip those an interrupted run finished.
    progress : bool
        Show progress bars.

    Returns
    -------
    dict of str to StudyResult

    Examples
    --------
    >>> import tempfile
    >>> res = run_studies(["robustness-scale"], tempfile.mkdtemp(), quick=True, echo=lambda *a, **k: None)
    >>> res["robustness-scale"].numbers["samples"]
    10000
    """
    import matplotlib

    matplotlib.use("Agg")
    all_names = available()
    if names == ["all"]:
        names = all_names
    unknown = [n for n in names if n not in _REGISTRY]
    if unknown:
        raise InputError(f"study name must be one of {all_names} or 'all'; got {unknown}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    sections = ["# overactuated reproduction report\n"]
    with dask_session(scheduler, workers=workers, client=client, progress=progress) as session:
        echo(f"chunks run on the {session.description}", flush=True)
        for i, name in enumerate(names, 1):
            st = _REGISTRY[name]
            ctx = StudyContext(name=name, out_dir=out / name, quick=quick, resume=resume)
            ctx.out_dir.mkdir(parents=True, exist_ok=True)
            echo(f"[{i}/{len(names)}] {name}: {st.title} ...", flush=True)
            t0 = time.perf_counter()
            res = st.func(ctx)
            elapsed = time.perf_counter() - t0
            numbers = dict(res.numbers)
            numbers["elapsed_s"] = elapsed
            (ctx.out_dir / "results.json").write_text(json.dumps(_jsonable(numbers), indent=2))
            figs = "".join(f"\n![{Path(f).stem}]({name}/{Path(f).name})\n" for f in res.figures)
            sections.append(f"## {res.title} (`{name}`)\n\n{res.markdown.strip()}\n{figs}\n")
            results[name] = res
            echo(f"[{i}/{len(names)}] {name}: done in {elapsed:.1f} s", flush=True)
    (out / "report.md").write_text("\n".join(sections))
    return results
