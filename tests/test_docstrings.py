"""Every public function, class and method of thesislib documents its arguments and results.

Modelled on python-control's docstring test: numpydoc parses each docstring, and every
argument of the signature must appear under ``Parameters`` (or ``Attributes`` for a
dataclass), every documented name must be an argument, and a function that returns
something must say what under ``Returns``.  The test fails with the list of what is missing.
"""

from __future__ import annotations

import dataclasses
import doctest
import importlib
import inspect
import pkgutil
import re
import warnings

import pytest

numpydoc = pytest.importorskip("numpydoc.docscrape")

import thesislib  # noqa: E402


def _public_modules() -> list[str]:
    """Every module of the package whose dotted path has no private part, found by walking it
    (so that a module added or moved by a redesign is checked without editing this list)."""
    found = []
    for info in pkgutil.walk_packages(thesislib.__path__, prefix="thesislib."):
        name = info.name.removeprefix("thesislib.")
        if not any(part.startswith("_") for part in name.split(".")):
            found.append(name)
    return sorted(found)


MODULES = [name for name in _public_modules()
           if hasattr(importlib.import_module(f"thesislib.{name}"), "__all__")]

def _documented(section) -> set[str]:
    names = set()
    for parameter in section:
        for name in re.split(r",\s*", parameter.name):
            name = name.strip().lstrip("*")
            if name:
                names.add(name)
    return names


def _public_objects():
    seen = set()
    for module_name in MODULES:
        module = importlib.import_module(f"thesislib.{module_name}")
        for name in module.__all__:
            obj = getattr(module, name)
            if id(obj) in seen or not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            seen.add(id(obj))
            yield f"{module_name}.{name}", obj
            if inspect.isclass(obj):
                for attribute, member in vars(obj).items():
                    if attribute.startswith("_"):
                        continue
                    function = member.__func__ if isinstance(member, staticmethod | classmethod) \
                        else member
                    if inspect.isfunction(function):
                        yield f"{module_name}.{name}.{attribute}", function


def _skip_class(cls) -> bool:
    # Exceptions and string enums take no arguments of their own; a protocol is documented
    # by its methods.
    return (issubclass(cls, Exception) or issubclass(cls, str)
            or getattr(cls, "_is_protocol", False))


def _problems(qualified: str, obj) -> list[str]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if inspect.isclass(obj):
            doc = numpydoc.ClassDoc(obj)
        else:
            doc = numpydoc.FunctionDoc(obj)
    if not "".join(doc["Summary"]).strip():
        return [f"{qualified}: no summary line"]
    if inspect.isclass(obj):
        if _skip_class(obj):
            return []
        if dataclasses.is_dataclass(obj):
            arguments = [f.name for f in dataclasses.fields(obj) if f.init]
        else:
            arguments = [p for p in inspect.signature(obj.__init__).parameters if p != "self"]
        documented = (_documented(doc["Parameters"]) | _documented(doc["Attributes"])
                      | _documented(doc["Other Parameters"]))
        extra = []
    else:
        signature = inspect.signature(obj)
        arguments = [p for p in signature.parameters if p not in ("self", "cls")]
        documented = _documented(doc["Parameters"]) | _documented(doc["Other Parameters"])
        extra = sorted(documented - set(arguments))
    missing = [a for a in arguments if a not in documented]
    problems = []
    if missing:
        problems.append(f"{qualified}: undocumented arguments {missing}")
    if extra:
        problems.append(f"{qualified}: documents {extra}, which are not arguments")
    if not inspect.isclass(obj):
        annotation = inspect.signature(obj).return_annotation
        returns_nothing = annotation in ("None", None)
        if not returns_nothing and not (doc["Returns"] or doc["Yields"]):
            problems.append(f"{qualified}: no Returns section (annotate '-> None' if it returns "
                            "nothing)")
    return problems


def test_every_public_object_is_documented():
    problems = [p for name, obj in _public_objects() for p in _problems(name, obj)]
    assert not problems, f"{len(problems)} documentation problems:\n" + "\n".join(problems)


def test_every_public_property_has_a_docstring():
    undocumented = []
    for module_name in MODULES:
        module = importlib.import_module(f"thesislib.{module_name}")
        for name in module.__all__:
            obj = getattr(module, name)
            if not inspect.isclass(obj):
                continue
            for attribute, member in vars(obj).items():
                if (isinstance(member, property) and not attribute.startswith("_")
                        and not (member.__doc__ or "").strip()):
                    undocumented.append(f"{module_name}.{name}.{attribute}")
    assert not undocumented, f"properties without a docstring: {undocumented}"


def test_the_flat_namespace_exports_documented_objects():
    exported = [getattr(thesislib, name) for name in thesislib.__all__]
    assert exported, "thesislib.__all__ is empty"
    for obj in exported:
        if inspect.isfunction(obj) or inspect.isclass(obj):
            assert inspect.getdoc(obj), f"{obj!r} has no docstring"


def test_the_checker_catches_an_undocumented_argument():
    def undocumented(first, second) -> int:
        """Add two numbers.

        Parameters
        ----------
        first : int
        """
        return first + second

    problems = _problems("undocumented", undocumented)
    assert any("second" in p for p in problems)
    assert any("Returns" in p for p in problems)


@pytest.mark.parametrize("module_name", MODULES)
def test_docstring_examples_run(module_name):
    module = importlib.import_module(f"thesislib.{module_name}")
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in doctest.DocTestFinder().find(module, module.__name__):
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed"


_ROLE = re.compile(r":(?:func|class|meth|attr|data|mod):`~?([A-Za-z_][\w.]*)`")


def _resolves(target: str, module, owner=None) -> bool:
    """Whether a cross-reference names something as Sphinx would find it: in the class the
    docstring belongs to, its module, thesislib, or an importable module."""
    target = target.removeprefix("thesislib.")
    if any(part.startswith("_") for part in target.split(".")):
        return False        # the API reference documents public names only
    for base in (owner, module, thesislib):
        if base is None:
            continue
        obj = base
        for part in target.split("."):
            obj = getattr(obj, part, None)
            if obj is None:
                break
        if obj is not None:
            return True
    for name in (f"thesislib.{target}", target):
        try:
            importlib.import_module(name)
            return True
        except ImportError:
            head, _, tail = name.rpartition(".")
            try:
                if head and hasattr(importlib.import_module(head), tail):
                    return True
            except ImportError:
                pass
    return False


def test_cross_references_in_docstrings_resolve():
    # the book builds with nitpicky Sphinx: an unresolved :func:`...` fails it, so catch it here
    missing = []
    for module_name in MODULES:
        module = importlib.import_module(f"thesislib.{module_name}")
        texts = [(module_name, module.__doc__ or "", None)]
        texts += list(_public_docstrings(module_name, module))
        for where, text, owner in texts:
            for target in _ROLE.findall(text):
                if not _resolves(target, module, owner):
                    missing.append(f"{where}: {target}")
    assert not missing, "unresolved cross-references:\n" + "\n".join(missing)


def _public_docstrings(module_name, module):
    for name in module.__all__:
        obj = getattr(module, name)
        owner = obj if inspect.isclass(obj) else None if inspect.isroutine(obj) else type(obj)
        yield f"{module_name}.{name}", getattr(obj, "__doc__", None) or "", owner
        if inspect.isclass(obj):
            for attribute, member in vars(obj).items():
                if not attribute.startswith("_") and getattr(member, "__doc__", None):
                    plain = inspect.isroutine(member) or isinstance(member, property | staticmethod
                                                                     | classmethod)
                    yield f"{module_name}.{name}.{attribute}", member.__doc__, \
                        obj if plain else type(member)
