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


@dataclass
class StudyContext:
    """What a study gets: its output folder and whether to run a reduced version.

    ``quick=True`` runs fewer samples or smaller sizes (used by the tests); the
    README's numbers come from the full run.
    """

    name: str
    out_dir: Path
    quick: bool = False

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
    """A study's outcome: a markdown section, JSON-able numbers and figure paths."""

    title: str
    markdown: str
    numbers: dict
    figures: list = field(default_factory=list)


@dataclass(frozen=True)
class _Study:
    name: str
    title: str
    func: Callable[[StudyContext], StudyResult]
    order: int


_REGISTRY: dict[str, _Study] = {}
_DISCOVERED = False


def study(name: str, title: str, *, order: int = 100):
    """Register ``func(ctx) -> StudyResult`` as the study ``name``."""
    def deco(func):
        if name in _REGISTRY and _REGISTRY[name].func is not func:
            raise RuntimeError(f"study {name!r} registered twice")
        _REGISTRY[name] = _Study(name, title, func, order)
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


def available() -> list[str]:
    """Names of all studies, in the order ``reproduce all`` runs them."""
    _discover()
    return [s.name for s in sorted(_REGISTRY.values(), key=lambda s: (s.order, s.name))]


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


def run_studies(names: list[str], out: Path, *, quick: bool = False, echo=print) -> dict:
    """Run the named studies (or all for ``["all"]``), writing into ``out``.

    Returns a dict name -> StudyResult. Writes ``out/report.md`` with one section
    per study, and ``out/NAME/results.json`` plus figures per study.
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
    for i, name in enumerate(names, 1):
        st = _REGISTRY[name]
        ctx = StudyContext(name=name, out_dir=out / name, quick=quick)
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
