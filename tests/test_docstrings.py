"""Every public function and class has a numpydoc docstring with a runnable Examples section.

The public names are those of the API reference (``docs/_ext/public_api.py``: every
subpackage's lazy ``__all__``, the plain modules' own classes and functions), so a new
subpackage is checked as soon as it exists. For each name this test asserts:

* a docstring of its own (not a dataclass's generated signature, not inherited);
* an ``Examples`` section with at least one ``>>>`` line (the examples themselves run
  as doctests: ``--doctest-modules`` in ``pyproject.toml``);
* every parameter of the signature documented under ``Parameters`` or ``Other
  Parameters`` (for a class: its constructor's, which may also be documented under
  ``Attributes``, as the fields of a result dataclass are), and no ``Parameters``
  entry that the signature does not have.

Data (constants such as ``TARGETS``) have no docstring of their own and are not
checked. :data:`NO_EXAMPLE` lists the few names that cannot have a runnable example,
each with its reason. :data:`PENDING` names modules that other branches of issue 13
are rewriting with their Examples; their gaps are reported as expected failures
(``x`` in the summary) until those branches land, then the entry goes.
"""

from __future__ import annotations

import inspect
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "_ext"))
from public_api import api_modules, public_objects  # noqa: E402

if os.environ.get("CI"):
    from numpydoc.docscrape import NumpyDocString  # CI installs '.[test,docs]'
else:
    NumpyDocString = pytest.importorskip("numpydoc.docscrape",
                                         reason="pip install '.[docs]' for the docstring test").NumpyDocString

#: Public names without a runnable example, and why.
NO_EXAMPLE: dict[str, str] = {}

#: Modules (or single qualified names) being rewritten on another branch whose Examples
#: come with it: their gaps show as expected failures until it lands. Empty when every
#: landed name is complete.
PENDING: dict[str, str] = {}

_OBJECTS = [(name, obj) for name, obj in public_objects() if inspect.isclass(obj) or callable(obj)]


def _own_doc(obj) -> str:
    doc = obj.__doc__ or ""
    if inspect.isclass(obj) and doc.startswith(f"{obj.__name__}("):
        return ""  # the signature dataclasses write when a class has no docstring
    return inspect.cleandoc(doc)


def _signature_params(obj) -> list[str]:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    names = []
    for p in sig.parameters.values():
        if p.name == "self":
            continue
        prefix = "*" if p.kind is p.VAR_POSITIONAL else "**" if p.kind is p.VAR_KEYWORD else ""
        names.append(prefix + p.name)
    return names


def _documented(doc: NumpyDocString, section: str) -> set[str]:
    names = set()
    for entry in doc[section]:
        for part in entry.name.split(","):
            part = part.strip()
            if part:
                names.add(part)
    return names


def docstring_problems(name: str, obj) -> list[str]:
    """What is missing from the docstring of ``obj`` (empty when it is complete)."""
    text = _own_doc(obj)
    if not text.strip():
        return ["no docstring"]
    try:
        doc = NumpyDocString(text)
    except Exception as exc:  # numpydoc rejects malformed sections
        return [f"not a numpydoc docstring ({exc})"]
    problems = []
    examples = "\n".join(doc["Examples"])
    if ">>>" not in examples and name not in NO_EXAMPLE:
        problems.append("no Examples section with a >>> example")
    params = _signature_params(obj)
    documented = _documented(doc, "Parameters") | _documented(doc, "Other Parameters")
    if inspect.isclass(obj):
        documented |= _documented(doc, "Attributes")
    bare = {p.lstrip("*") for p in documented}
    missing = [p for p in params if p not in documented and p.lstrip("*") not in bare]
    if missing:
        problems.append(f"parameters not documented: {missing}")
    stale = sorted(p for p in _documented(doc, "Parameters") if p.lstrip("*") not in
                   {q.lstrip("*") for q in params})
    if stale and params:
        problems.append(f"documented parameters the signature does not have: {stale}")
    return problems


@pytest.mark.parametrize("name, obj", _OBJECTS, ids=[n for n, _ in _OBJECTS])
def test_public_docstring(name, obj):
    problems = docstring_problems(name, obj)
    # by where it is defined, so that a re-export (overactuated.LinearSystem) counts too
    home = f"{getattr(obj, '__module__', '')}.{getattr(obj, '__name__', '')}"
    pending = next((why for key, why in PENDING.items() if home.startswith(key + ".") or home == key), None)
    if problems and pending:
        pytest.xfail(f"{'; '.join(problems)} (pending: {pending})")
    assert not problems, f"{name}: {'; '.join(problems)}"


def test_every_api_module_has_a_docstring():
    missing = [m.name for m in api_modules() if not m.summary]
    assert not missing, f"modules without a docstring: {missing}"


def test_lists_name_real_objects():
    names = {n for n, _ in public_objects()}
    stale = sorted(set(NO_EXAMPLE) - names)
    assert not stale, f"NO_EXAMPLE names objects that are not public: {stale}"
    known = {m.name for m in api_modules()} | {f"{o.__module__}.{o.__name__}" for _, o in _OBJECTS}
    assert set(PENDING) <= known, f"PENDING names nothing public: {sorted(set(PENDING) - known)}"


def test_checker_finds_the_gaps():
    """The checks themselves can fail: a docstring with each defect is caught."""

    def good(a, b=1):
        """Add.

        Parameters
        ----------
        a, b : float

        Examples
        --------
        >>> good(1)
        2
        """
        return a + b

    def bad(a, c):
        """Add.

        Parameters
        ----------
        a : float
        b : float
        """

    assert docstring_problems("good", good) == []
    problems = docstring_problems("bad", bad)
    assert any("Examples" in p for p in problems)
    assert any("['c']" in p for p in problems)
    assert any("['b']" in p for p in problems)
    assert docstring_problems("nodoc", lambda x: x) == ["no docstring"]
