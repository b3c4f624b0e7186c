"""Every public function, class and method of thesislib documents its arguments and results.

Modelled on python-control's docstring test: numpydoc parses each docstring and the checkers
below compare it with the code, each returning the list of what it finds wrong (so that the
tests at the end can plant a fault and see it reported):

* :func:`argument_problems`: every argument of the signature appears under ``Parameters`` (or
  ``Attributes`` for a class), every documented parameter is an argument (for a class too:
  both ways), every documented attribute exists, and a function that returns something says
  what under ``Returns``;
* :func:`default_problems`: a default stated on the type line (``x : float, default 0.1``)
  is the signature's default, and a parameter documented ``optional`` has one;
* :func:`raises_problems`: a function, method, property or constructor whose own body has a
  ``raise`` statement that no ``try`` of the body catches, or calls a private helper of
  thesislib (``thesislib._validate`` or a ``_name`` of its own module or class) or a function
  defined in the body that raises, has a ``Raises`` section, and that section names (a base
  class of) every exception type it raises where the type can be read from the code (what a
  public function it calls raises is not followed: that function documents it);
* :func:`example_problems`: the docstring has an ``Examples`` section with a doctest; required
  of the main entry points (:data:`ENTRY_POINTS`), whose doctests run with every other doctest
  of the package.
"""

from __future__ import annotations

import ast
import builtins
import dataclasses
import doctest
import functools
import importlib
import importlib.util
import inspect
import math
import pkgutil
import re
import sys
import warnings

import numpy as np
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

#: The main entry points, which must show an example that runs (issue 27), as the place a
#: reader finds them (``module.name`` under ``thesislib``).  If one moves, it is looked up in
#: the flat namespace and in every public module before the test gives up.
ENTRY_POINTS = {
    "SampledDataMPC": "mpc.SampledDataMPC",
    "run_mpc": "mpc.run_mpc",
    "stabilize": "mpc.stabilize",
    "reorganize": "reorg.reorganize",
    "reorganization execute": "reorg.execute",
    "formation simulate": "formation.simulate",
    "pathfollow.follow": "pathfollow.follow",
    "solve_direct": "ocp.solve_direct",
    "solve_explicit": "explicit.solve_explicit",
    "sweep.map": "sweep.map",
    "Disc": "obstacles.Disc",
    "Rectangle": "obstacles.Rectangle",
    "simulate": "models.simulate",
    "KinematicModel": "models.KinematicModel",
}


# -- parsing --------------------------------------------------------------------------------
_PROPERTIES = (property, functools.cached_property)


def _doc(obj):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if inspect.isclass(obj):
            return numpydoc.ClassDoc(obj, config={"show_class_members": False})
        if isinstance(obj, _PROPERTIES):
            return numpydoc.NumpyDocString(inspect.getdoc(obj) or "")
        return numpydoc.FunctionDoc(obj)


def _names(parameter) -> list[str]:
    return [name.strip().lstrip("*") for name in re.split(r",\s*", parameter.name)
            if name.strip().lstrip("*")]


def _documented(section) -> set[str]:
    return {name for parameter in section for name in _names(parameter)}


def _skip_class(cls) -> bool:
    # Exceptions and string enums take no arguments of their own; a protocol is documented
    # by its methods.
    return (issubclass(cls, Exception) or issubclass(cls, str)
            or getattr(cls, "_is_protocol", False))


def _class_arguments(cls) -> list[str]:
    if dataclasses.is_dataclass(cls):
        return [f.name for f in dataclasses.fields(cls) if f.init]
    try:
        signature = inspect.signature(cls)
    except (TypeError, ValueError):
        return []
    return list(signature.parameters)       # ``*names`` and ``**options`` as functions have


@functools.cache
def _tree_of_file(filename: str) -> ast.Module | None:
    try:
        with open(filename, encoding="utf-8") as handle:
            return ast.parse(handle.read())
    except (OSError, SyntaxError):
        return None


def _definition(obj) -> ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef | None:
    """The syntax tree of a function's or class's definition, found in its module's file by
    its first line (decorators included)."""
    obj = inspect.unwrap(obj)
    try:
        filename = inspect.getsourcefile(obj)
        if inspect.isclass(obj):
            first = inspect.getsourcelines(obj)[1]
            kinds: tuple = (ast.ClassDef,)
        else:
            first = obj.__code__.co_firstlineno
            kinds = (ast.FunctionDef, ast.AsyncFunctionDef)
    except (OSError, TypeError, AttributeError):
        return None
    tree = _tree_of_file(filename) if filename else None
    if tree is None:
        return None
    for node in ast.walk(tree):
        if isinstance(node, kinds):
            lines = [node.lineno] + [d.lineno for d in node.decorator_list]
            if first in lines:
                return node
    return None


def _attributes_set(cls) -> set[str]:
    """Names assigned as ``self.name = ...`` (or annotated) anywhere in the class's body."""
    names: set[str] = set()
    for klass in cls.__mro__:
        if klass is object or not klass.__module__.startswith(("thesislib", cls.__module__)):
            continue
        node = _definition(klass)
        if node is None:
            continue
        for sub in ast.walk(node):
            targets = []
            if isinstance(sub, ast.Assign):
                targets = sub.targets
            elif isinstance(sub, ast.AnnAssign | ast.AugAssign):
                targets = [sub.target]
            for target in targets:
                for leaf in ast.walk(target):
                    if (isinstance(leaf, ast.Attribute) and isinstance(leaf.value, ast.Name)
                            and leaf.value.id == "self"):
                        names.add(leaf.attr)
            if isinstance(sub, ast.Call) and getattr(sub.func, "attr", None) == "__setattr__" \
                    and len(sub.args) >= 2 and isinstance(sub.args[1], ast.Constant):
                names.add(str(sub.args[1].value))       # object.__setattr__(self, "x", ...)
    return names


# -- checker 1: arguments, attributes, returns -------------------------------------------------
def argument_problems(qualified: str, obj) -> list[str]:
    """Arguments documented both ways (functions and classes), attributes that exist, and a
    Returns section where the function returns something."""
    doc = _doc(obj)
    if not "".join(doc["Summary"]).strip():
        return [f"{qualified}: no summary line"]
    if isinstance(obj, _PROPERTIES):
        return []
    problems = []
    if inspect.isclass(obj):
        if _skip_class(obj):
            return []
        arguments = _class_arguments(obj)
        parameters = _documented(doc["Parameters"]) | _documented(doc["Other Parameters"])
        attributes = _documented(doc["Attributes"])
        documented = parameters | attributes
        fields = ([f.name for f in dataclasses.fields(obj)]
                  if dataclasses.is_dataclass(obj) else [])
        missing = [a for a in dict.fromkeys(arguments + fields)
                   if a not in documented and not a.startswith("_")]
        extra = sorted(parameters - set(arguments))
        if extra:
            problems.append(f"{qualified}: documents parameters {extra}, which the constructor "
                            f"does not take")
        existing = set(arguments) | set(fields) | _attributes_set(obj)
        ghosts = sorted(a for a in attributes - existing if not hasattr(obj, a))
        if ghosts:
            problems.append(f"{qualified}: documents attributes {ghosts}, which it does not have")
    else:
        signature = inspect.signature(obj)
        arguments = [p for p in signature.parameters if p not in ("self", "cls")]
        documented = _documented(doc["Parameters"]) | _documented(doc["Other Parameters"])
        missing = [a for a in arguments if a not in documented]
        extra = sorted(documented - set(arguments))
        if extra:
            problems.append(f"{qualified}: documents {extra}, which are not arguments")
    if missing:
        problems.insert(0, f"{qualified}: undocumented arguments {missing}")
    if not inspect.isclass(obj):
        annotation = inspect.signature(obj).return_annotation
        returns_nothing = annotation in ("None", None)
        if not returns_nothing and not (doc["Returns"] or doc["Yields"]):
            problems.append(f"{qualified}: no Returns section (annotate '-> None' if it returns "
                            "nothing)")
    return problems


# -- checker 2: documented defaults ------------------------------------------------------------
_DEFAULT = re.compile(r"^(?:.*,)?\s*default(?:\s*[:=](?![a-z]+:`)\s*|\s+)(?P<value>.+?)\s*$",
                      re.IGNORECASE)
_OPTIONAL = re.compile(r"(?:^|,)\s*optional\s*$", re.IGNORECASE)
_ROLE_TEXT = re.compile(r":[a-z]+:`~?([^`]+)`")
_NO_DEFAULT = object()


def _signature_defaults(obj) -> dict[str, tuple[object, str | None]]:
    """``name -> (default value, its source text or None)`` of the arguments with a default
    (for a class, of its constructor or its dataclass fields)."""
    defaults: dict[str, tuple[object, str | None]] = {}
    if inspect.isclass(obj) and dataclasses.is_dataclass(obj):
        node = _definition(obj)
        texts: dict[str, str] = {}
        for statement in node.body if node is not None else []:
            if isinstance(statement, ast.AnnAssign) and isinstance(statement.target, ast.Name) \
                    and statement.value is not None:
                value = statement.value
                text = ast.unparse(value)
                if isinstance(value, ast.Call) and getattr(value.func, "id", "") == "field":
                    text = None
                    for keyword in value.keywords:
                        if keyword.arg == "default":
                            text = ast.unparse(keyword.value)
                        elif keyword.arg == "default_factory":
                            text = ast.unparse(keyword.value) + "()"
                texts[statement.target.id] = text
        for f in dataclasses.fields(obj):
            if not f.init:
                continue
            if f.default is not dataclasses.MISSING:
                defaults[f.name] = (f.default, texts.get(f.name))
            elif f.default_factory is not dataclasses.MISSING:
                defaults[f.name] = (f.default_factory(), texts.get(f.name))
        return defaults
    function = obj.__init__ if inspect.isclass(obj) else obj
    try:
        signature = inspect.signature(obj)
    except (TypeError, ValueError):
        return defaults
    texts = {}
    node = _definition(function) if inspect.isfunction(inspect.unwrap(function)) else None
    if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
        arguments = node.args.posonlyargs + node.args.args
        for argument, value in zip(arguments[len(arguments) - len(node.args.defaults):],
                                   node.args.defaults, strict=True):
            texts[argument.arg] = ast.unparse(value)
        for argument, value in zip(node.args.kwonlyargs, node.args.kw_defaults, strict=True):
            if value is not None:
                texts[argument.arg] = ast.unparse(value)
    for name, p in signature.parameters.items():
        if p.default is not p.empty:
            defaults[name] = (p.default, texts.get(name))
    return defaults


def _split_values(text: str, count: int) -> list[str]:
    """The defaults of ``count`` parameters documented on one line: ``a, b : float, default 1
    and 2`` (or ``1, 2``) gives one to each, a single value is shared."""
    if count > 1:
        parts, depth, start = [], 0, 0
        for match in re.finditer(r"[([{]|[)\]}]|\s+and\s+|,\s*", text):
            token = match.group()
            if token in "([{":
                depth += 1
            elif token in ")]}":
                depth -= 1
            elif depth == 0:
                parts.append(text[start:match.start()])
                start = match.end()
        parts.append(text[start:])
        if len(parts) == count:
            return parts
    return [text] * count


def _plain(text: str) -> str:
    text = _ROLE_TEXT.sub(r"\1", text).strip().rstrip(".").strip()
    if text.startswith("``") and text.endswith("``"):
        text = text[2:-2]
    return text.strip()


def _same(a, b) -> bool:
    if a is b:
        return True
    if isinstance(a, bool | np.bool_) != isinstance(b, bool | np.bool_):
        return False
    try:
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            return bool(np.array_equal(a, b))
        if isinstance(a, float | int) and isinstance(b, float | int):
            return a == b or math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
        if type(a) is not type(b) and not (isinstance(a, type(b)) or isinstance(b, type(a))):
            return False
        equal = a == b
        return bool(equal) if isinstance(equal, bool | np.bool_) else False
    except Exception:
        return False


def _namespace(obj) -> dict:
    function = obj.__init__ if inspect.isclass(obj) else obj
    namespace = dict(vars(builtins))
    namespace.update(getattr(inspect.unwrap(function), "__globals__", {}))
    module = sys.modules.get(getattr(obj, "__module__", ""), None)
    if module is not None:
        namespace.update(vars(module))
    namespace.update({"np": np, "numpy": np, "math": math, "pi": math.pi, "inf": math.inf,
                      "thesislib": thesislib})
    return namespace


def _evaluate(text: str, namespace: dict):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        pass
    try:
        return eval(text, dict(namespace))      # the docstring's own text, e.g. np.inf, pi/6
    except Exception:
        pass
    try:
        return importlib.import_module(text)    # e.g. "default numpy"
    except Exception:
        pass
    head, _, tail = text.rpartition(".")
    try:
        return getattr(importlib.import_module(head), tail)
    except Exception:
        return _NO_DEFAULT


def default_problems(qualified: str, obj) -> list[str]:
    """A default stated on a type line that is not the signature's, or a parameter documented
    ``optional`` (or with a default) that the signature requires."""
    if inspect.isclass(obj) and _skip_class(obj) or isinstance(obj, _PROPERTIES):
        return []
    doc = _doc(obj)
    defaults = _signature_defaults(obj)
    namespace = None
    problems = []
    sections = ["Parameters", "Other Parameters"] + (["Attributes"] if inspect.isclass(obj)
                                                     else [])
    for section in sections:
        for parameter in doc[section]:
            kind = " ".join(parameter.type.split())
            stated = _DEFAULT.match(kind)
            optional = _OPTIONAL.search(kind)
            if not (stated or optional):
                continue
            names = _names(parameter)
            values = _split_values(stated["value"], len(names)) if stated else []
            for index, name in enumerate(names):
                if name not in defaults:
                    if section == "Attributes":
                        continue
                    said = f"default {stated['value']}" if stated else "optional"
                    problems.append(f"{qualified}: {name} is documented '{said}' but the "
                                    f"signature has no default")
                    continue
                if not stated:
                    continue
                value, source = defaults[name]
                text = _plain(values[index])
                if source is not None and text.replace(" ", "") == source.replace(" ", ""):
                    continue
                if text in (repr(value), str(value)):
                    continue
                if namespace is None:
                    namespace = _namespace(obj)
                documented = _evaluate(text, namespace)
                if _same(documented, value):
                    continue
                if (len(names) > 1 and len(set(values)) == 1
                        and isinstance(documented, tuple | list)
                        and len(documented) == len(names) and _same(documented[index], value)):
                    continue                # "a, b : float, default PAIR", one entry each
                shown = source if source is not None else repr(value)
                problems.append(f"{qualified}: {name} is documented 'default {text}' but the "
                                f"signature's default is {shown}")
    return problems


# -- checker 3: Raises -------------------------------------------------------------------------
_UNKNOWN = "an exception"


def _resolve(expression: ast.expr, namespace: dict, owner=None):
    """The object a name or dotted attribute refers to in a function's namespace (or on its
    class, for ``self.x``/``cls.x``), or None."""
    parts = []
    while isinstance(expression, ast.Attribute):
        parts.append(expression.attr)
        expression = expression.value
    if not isinstance(expression, ast.Name):
        return None
    if expression.id in ("self", "cls") and owner is not None:
        obj = owner
    elif expression.id in namespace:
        obj = namespace[expression.id]
    else:
        return None
    for part in reversed(parts):
        try:
            obj = inspect.getattr_static(obj, part)
        except AttributeError:
            return None
    return obj


def _exception_types(expression: ast.expr | None, namespace: dict) -> list:
    if expression is None:
        return []
    if isinstance(expression, ast.Tuple):
        return [t for element in expression.elts for t in _exception_types(element, namespace)]
    value = _resolve(expression, namespace)
    return [value] if isinstance(value, type) and issubclass(value, BaseException) else []


def _is_private_helper(target, caller_module: str) -> bool:
    """A function of thesislib (or of the caller's module) whose name or module is private:
    what it raises, its public caller raises."""
    module = getattr(target, "__module__", "") or ""
    name = getattr(target, "__name__", "") or ""
    return (inspect.isfunction(target) and (module.startswith("thesislib.")
                                            or module == caller_module)
            and (name.startswith("_") or "._" in module) and not name.startswith("__"))


class _RaiseFinder(ast.NodeVisitor):
    """The exceptions that escape a function's own body: its ``raise`` statements (not those
    caught by an enclosing ``try`` of the body) and what the private helpers it calls raise."""

    def __init__(self, namespace: dict, owner, seen: frozenset, body: list):
        self.namespace, self.owner, self.seen = namespace, owner, seen
        self.found: list = []
        self.caught: list[list] = []        # exception types of the enclosing try blocks
        self.handling: list[list] = []      # exception types of the enclosing except blocks
        # the functions defined inside the body: they raise where the body calls them
        self.local = {node.name: node for statement in body for node in _walk_body(statement)
                      if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)}
        self.entered: set[str] = set()

    def _record(self, types: list) -> None:
        for kind in types:
            if kind == _UNKNOWN or not any(issubclass(kind, c) for level in self.caught
                                           for c in level):
                self.found.append(kind)

    def visit_FunctionDef(self, node):      # a nested function raises when it is called
        return None

    visit_AsyncFunctionDef = visit_ClassDef = visit_Lambda = visit_FunctionDef

    def visit_Try(self, node):
        caught = []
        for handler in node.handlers:
            types = _exception_types(handler.type, self.namespace)
            caught.extend(types if handler.type is not None else [BaseException])
        self.caught.append(caught)
        for statement in node.body:
            self.visit(statement)
        self.caught.pop()
        for handler in node.handlers:
            self.handling.append(_exception_types(handler.type, self.namespace) or [_UNKNOWN])
            for statement in handler.body:
                self.visit(statement)
            self.handling.pop()
        for statement in node.orelse + node.finalbody:
            self.visit(statement)

    visit_TryStar = visit_Try

    def visit_Raise(self, node):
        if node.exc is None:                # re-raises what the handler caught
            self._record(self.handling[-1] if self.handling else [_UNKNOWN])
            return
        expression = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
        self._record(_exception_types(expression, self.namespace) or [_UNKNOWN])
        self.generic_visit(node)

    def visit_Call(self, node):
        if isinstance(node.func, ast.Name) and node.func.id in self.local \
                and node.func.id not in self.entered:
            self.entered.add(node.func.id)
            for statement in self.local[node.func.id].body:
                self.visit(statement)
            self.entered.discard(node.func.id)
        target = _resolve(node.func, self.namespace, self.owner)
        if isinstance(target, staticmethod | classmethod):
            target = target.__func__
        if _is_private_helper(target, self.namespace.get("__name__", "")) \
                and target not in self.seen:
            self._record(_raises_of(target, self.seen | {target}))
        self.generic_visit(node)


def _walk_body(node):
    """``ast.walk`` that does not enter a class defined in the body."""
    yield node
    if not isinstance(node, ast.ClassDef):
        for child in ast.iter_child_nodes(node):
            yield from _walk_body(child)


def _owner_of(function):
    """The class a function is a method of (by its qualified name), or None."""
    qualname = getattr(function, "__qualname__", "")
    if "." not in qualname or "<locals>" in qualname:
        return None
    obj = sys.modules.get(function.__module__)
    for part in qualname.split(".")[:-1]:
        obj = getattr(obj, part, None)
    return obj if inspect.isclass(obj) else None


def _raises_of(function, seen: frozenset = frozenset(), owner=None) -> list:
    """The exception types (or :data:`_UNKNOWN`) that ``function``'s own body raises."""
    function = inspect.unwrap(function)
    node = _definition(function)
    if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
        return []
    namespace = dict(vars(builtins))
    namespace.update(function.__globals__)
    if function.__closure__:
        for name, cell in zip(function.__code__.co_freevars, function.__closure__, strict=True):
            try:
                namespace[name] = cell.cell_contents
            except ValueError:
                pass
    finder = _RaiseFinder(namespace, owner or _owner_of(function), seen | {function}, node.body)
    for statement in node.body:
        finder.visit(statement)
    return finder.found


def _raised_by(obj) -> list:
    if isinstance(obj, functools.cached_property):
        return _raises_of(obj.func)
    if isinstance(obj, property):
        return [t for f in (obj.fget, obj.fset, obj.fdel) if f is not None
                for t in _raises_of(f)]
    if inspect.isclass(obj):
        return [t for name in ("__new__", "__init__", "__post_init__")
                if inspect.isfunction(vars(obj).get(name))
                for t in _raises_of(vars(obj)[name], owner=obj)]
    return _raises_of(obj)


def _documented_exceptions(section, namespace: dict) -> tuple[list, set[str]]:
    classes, names = [], set()
    for entry in section:
        for text in re.split(r",\s*|\s+or\s+", f"{entry.name} {entry.type}".strip()):
            text = _plain(text)
            if not text:
                continue
            names.add(text.rpartition(".")[2])
            value = _evaluate(text, namespace) if re.fullmatch(r"[\w.]+", text) else None
            if isinstance(value, type) and issubclass(value, BaseException):
                classes.append(value)
    return classes, names


def raises_problems(qualified: str, obj) -> list[str]:
    """No Raises section where the code raises, or one that does not name what it raises."""
    if inspect.isclass(obj) and _skip_class(obj):
        return []
    raised = _raised_by(obj)
    if not raised:
        return []
    doc = _doc(obj)
    section = list(doc["Raises"])
    if inspect.isclass(obj) and not section and inspect.isfunction(vars(obj).get("__init__")):
        section = list(_doc(vars(obj)["__init__"])["Raises"])
    kinds = sorted({k.__name__ for k in raised if k != _UNKNOWN}) or [_UNKNOWN]
    if not section:
        return [f"{qualified}: raises {', '.join(kinds)} but has no Raises section"]
    classes, names = _documented_exceptions(section, _namespace(obj))
    unnamed = sorted({k.__name__ for k in raised if k != _UNKNOWN
                      and not any(issubclass(k, c) for c in classes)
                      and k.__name__ not in names})
    if unnamed:
        return [f"{qualified}: raises {', '.join(unnamed)}, which its Raises section does not "
                f"name"]
    return []


# -- checker 4: Examples -----------------------------------------------------------------------
def example_problems(qualified: str, obj) -> list[str]:
    """No Examples section, or one without a doctest (``>>>``) to run."""
    text = "\n".join(_doc(obj)["Examples"])
    if not text.strip():
        return [f"{qualified}: no Examples section"]
    if not doctest.DocTestParser().get_examples(text):
        return [f"{qualified}: its Examples section has no doctest (>>>) to run"]
    return []


def check(qualified: str, obj) -> list[str]:
    """Every problem the checkers find in one object."""
    return (argument_problems(qualified, obj) + default_problems(qualified, obj)
            + raises_problems(qualified, obj))


# -- what is checked ---------------------------------------------------------------------------
def _members(qualified: str, cls):
    for attribute, member in vars(cls).items():
        if attribute.startswith("_"):
            continue
        function = member.__func__ if isinstance(member, staticmethod | classmethod) else member
        if inspect.isfunction(function):
            yield f"{qualified}.{attribute}", function
        elif isinstance(member, _PROPERTIES):
            yield f"{qualified}.{attribute}", member


def module_objects(module, prefix: str | None = None, seen: set | None = None):
    """``(qualified name, object)`` of the public functions, classes, methods and properties
    a module exports in ``__all__``."""
    prefix = prefix if prefix is not None else module.__name__
    seen = set() if seen is None else seen
    for name in module.__all__:
        obj = getattr(module, name)
        if id(obj) in seen or not (inspect.isfunction(obj) or inspect.isclass(obj)):
            continue
        seen.add(id(obj))
        yield f"{prefix}.{name}", obj
        if inspect.isclass(obj):
            yield from _members(f"{prefix}.{name}", obj)


def module_problems(module, prefix: str | None = None) -> list[str]:
    """Every problem the checkers find in the public objects of a module."""
    return [p for name, obj in module_objects(module, prefix) for p in check(name, obj)]


def _public_objects():
    seen: set = set()
    for module_name in MODULES:
        module = importlib.import_module(f"thesislib.{module_name}")
        yield from module_objects(module, module_name, seen)


def _entry_point(dotted: str):
    module_name, _, name = dotted.rpartition(".")
    try:
        return getattr(importlib.import_module(f"thesislib.{module_name}"), name)
    except (ImportError, AttributeError):
        pass
    if name in thesislib.__all__:
        return getattr(thesislib, name)
    found = {id(getattr(importlib.import_module(f"thesislib.{m}"), name)):
             getattr(importlib.import_module(f"thesislib.{m}"), name)
             for m in MODULES if name in importlib.import_module(f"thesislib.{m}").__all__}
    return next(iter(found.values())) if len(found) == 1 else None


# -- the tests of the library -----------------------------------------------------------------
def _report(problems: list[str]) -> str:
    by_module: dict[str, int] = {}
    for problem in problems:
        module = problem.split(".")[0]
        by_module[module] = by_module.get(module, 0) + 1
    counts = ", ".join(f"{m} {n}" for m, n in sorted(by_module.items()))
    return f"{len(problems)} documentation problems ({counts}):\n" + "\n".join(problems)


def test_every_public_object_documents_its_arguments():
    problems = [p for name, obj in _public_objects() for p in argument_problems(name, obj)]
    assert not problems, _report(problems)


def test_documented_defaults_are_the_signature_defaults():
    problems = [p for name, obj in _public_objects() for p in default_problems(name, obj)]
    assert not problems, _report(problems)


def test_what_raises_has_a_raises_section():
    problems = [p for name, obj in _public_objects() for p in raises_problems(name, obj)]
    assert not problems, _report(problems)


def test_every_public_property_has_a_docstring():
    undocumented = []
    for module_name in MODULES:
        module = importlib.import_module(f"thesislib.{module_name}")
        for name in module.__all__:
            obj = getattr(module, name)
            if not inspect.isclass(obj):
                continue
            for attribute, member in vars(obj).items():
                if (isinstance(member, _PROPERTIES) and not attribute.startswith("_")
                        and not (member.__doc__ or "").strip()):
                    undocumented.append(f"{module_name}.{name}.{attribute}")
    assert not undocumented, f"properties without a docstring: {undocumented}"


def test_the_flat_namespace_exports_documented_objects():
    exported = [getattr(thesislib, name) for name in thesislib.__all__]
    assert exported, "thesislib.__all__ is empty"
    for obj in exported:
        if inspect.isfunction(obj) or inspect.isclass(obj):
            assert inspect.getdoc(obj), f"{obj!r} has no docstring"


@pytest.mark.parametrize("entry", sorted(ENTRY_POINTS))
def test_main_entry_points_show_an_example(entry):
    obj = _entry_point(ENTRY_POINTS[entry])
    assert obj is not None, f"{entry}: not found at thesislib.{ENTRY_POINTS[entry]}"
    problems = example_problems(ENTRY_POINTS[entry], obj)
    assert not problems, problems
    # the example runs: test_docstring_examples_run runs it with its module's doctests
    assert any(obj in _doctest_owners(importlib.import_module(f"thesislib.{m}"))
               for m in MODULES), f"{entry}: no public module's doctests include its example"


def _doctest_owners(module) -> list:
    """The objects whose doctests :func:`_doctests` runs for ``module``."""
    owners = [obj for name, obj in vars(module).items()
              if (inspect.isfunction(obj) or inspect.isclass(obj))
              and getattr(obj, "__module__", None) == module.__name__]
    return owners + _exported_from_private(module)


def _exported_from_private(module) -> list:
    """Objects ``module`` exports that are defined in a module whose doctests nobody runs (a
    private submodule): their examples run with the exporting module's."""
    public = {f"thesislib.{m}" for m in MODULES}
    return [obj for name in module.__all__
            if (inspect.isfunction(obj := getattr(module, name)) or inspect.isclass(obj))
            and getattr(obj, "__module__", None) not in public
            and (getattr(obj, "__module__", "") or "").startswith("thesislib")]


def _doctests(module) -> list[doctest.DocTest]:
    finder = doctest.DocTestFinder()
    tests = finder.find(module, module.__name__)
    names = {test.name for test in tests}
    for obj in _exported_from_private(module):
        for test in finder.find(obj, f"{module.__name__}.{obj.__name__}",
                                globs=dict(vars(module))):
            if test.name not in names:
                tests.append(test)
                names.add(test.name)
    return tests


@pytest.mark.parametrize("module_name", MODULES)
def test_docstring_examples_run(module_name):
    module = importlib.import_module(f"thesislib.{module_name}")
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in _doctests(module):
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


# -- the tests of the checkers: planted faults must be reported --------------------------------
def test_the_checker_catches_an_undocumented_argument():
    def undocumented(first, second) -> int:
        """Add two numbers.

        Parameters
        ----------
        first : int
        """
        return first + second

    problems = argument_problems("undocumented", undocumented)
    assert any("second" in p for p in problems)
    assert any("Returns" in p for p in problems)


PLANTED = '''
"""A module with three planted documentation faults, each beside its correct twin."""

import dataclasses
import functools
import math

from thesislib._validate import positive_number

__all__ = ["wrong_default", "right_default", "raises_undocumented", "raises_documented",
           "validates_undocumented", "validates_documented", "raises_other_type",
           "raises_in_a_local_function",
           "ExtraParameter", "RightParameters", "ExtraField", "MissingField",
           "ChecksInInit"]


PAIR = (0.5, 1.5)


def wrong_default(x: float = 0.2, ops="numpy", lo=0.0, hi=1.0) -> float:
    """Scale a number.

    Parameters
    ----------
    x : float, default 0.1
        The number.
    ops : str, default "numpy"
        Ignored.
    lo, hi : float, default 0.0 and 2.0
        Ignored.

    Returns
    -------
    float
    """
    return 2.0 * x


def right_default(x: float = 0.1, ops="numpy", y=None, z=1.0, lo=(0, 1), hi=2,
                  law=positive_number, other=math.inf, first=PAIR[0],
                  second=PAIR[1]) -> float:
    """Scale a number.

    Parameters
    ----------
    x : float, default 0.1
        The number.
    ops : str, default "numpy"
        Ignored.
    y : float or None, optional
        Ignored.
    z : float, default: 1
        Ignored.
    lo, hi : float, default (0, 1) and 2
        Ignored.
    first, second : float, default PAIR
        Ignored.
    law : callable, default :func:`positive_number`
        Ignored.
    other : float, default ``math.inf``
        Ignored.

    Returns
    -------
    float
    """
    return 2.0 * x


def raises_undocumented(x: float) -> float:
    """The square root of a number.

    Parameters
    ----------
    x : float
        A number ``>= 0``.

    Returns
    -------
    float
    """
    if x < 0:
        raise ValueError(f"x must be >= 0; got {x}")
    return x ** 0.5


def raises_documented(x: float) -> float:
    """The square root of a number.

    Parameters
    ----------
    x : float
        A number ``>= 0``.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If ``x < 0``.
    """
    try:
        x = float(x)
    except TypeError:
        raise ValueError(f"x must be a number; got {x!r}") from None
    if x < 0:
        raise ValueError(f"x must be >= 0; got {x}")
    return x ** 0.5


def validates_undocumented(x: float) -> float:
    """The reciprocal of a positive number.

    Parameters
    ----------
    x : float
        A number ``> 0``.

    Returns
    -------
    float
    """
    return 1.0 / positive_number(x, "x")


def validates_documented(x: float) -> float:
    """The reciprocal of a positive number.

    Parameters
    ----------
    x : float
        A number ``> 0``.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If ``x`` is not a finite positive number.
    """
    def helper(y):
        raise RuntimeError("not called")       # a nested function raises only when called

    try:
        raise KeyError("caught at once")
    except KeyError:
        pass
    return 1.0 / positive_number(x, "x")


def raises_in_a_local_function(x) -> float:
    """The reciprocal of a number.

    Parameters
    ----------
    x : float
        A number.

    Returns
    -------
    float
    """
    def check(y):
        if y == 0:
            raise ZeroDivisionError("x must not be 0")
        return y

    return 1.0 / check(x)


def raises_other_type(x) -> float:
    """The reciprocal of a positive number.

    Parameters
    ----------
    x : float
        A number ``> 0``.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If ``x`` is not positive.
    """
    if not isinstance(x, float):
        raise TypeError("x must be a float")
    return 1.0 / positive_number(x, "x")


class ExtraParameter:
    """A pair of numbers.

    Parameters
    ----------
    a : float
        First number.
    b : float
        Second number.
    c : float
        Not a parameter at all.
    """

    def __init__(self, a, b):
        self.a, self.b = a, b


class RightParameters:
    """A pair of numbers.

    Parameters
    ----------
    a : float
        First number.
    b : float, default 1.0
        Second number.
    *more : float
        Ignored.

    Attributes
    ----------
    total : float
        ``a + b``.
    """

    def __init__(self, a, b=1.0, *more):
        self.a, self.b = a, b
        self.total = a + b


@dataclasses.dataclass(frozen=True)
class ExtraField:
    """A pair of numbers.

    Parameters
    ----------
    a : float
        First number.
    b : float, default 2.0
        Second number.
    c : float
        Not a field.

    Attributes
    ----------
    ghost : float
        Not an attribute.
    """

    a: float
    b: float = 1.0


@dataclasses.dataclass(frozen=True)
class MissingField:
    """A pair of numbers.

    Parameters
    ----------
    a : float
        First number.
    """

    a: float
    b: float = dataclasses.field(default=1.0)
    computed: float = dataclasses.field(init=False, default=0.0)


@dataclasses.dataclass
class ChecksInInit:
    """A positive number.

    Parameters
    ----------
    a : float
        The number.
    """

    a: float

    def __post_init__(self):
        self._check()

    def _check(self):
        if self.a <= 0:
            raise ValueError("a must be positive")

    @property
    def half(self) -> float:
        """Half the number."""
        if self.a > 1e300:
            raise OverflowError("too large")
        return self.a / 2

    @functools.cached_property
    def root(self) -> float:
        """The square root of the number."""
        return _root(self.a)


def _root(a):
    if a < 0:
        raise ArithmeticError("negative")
    return a ** 0.5
'''


@pytest.fixture(scope="module")
def planted(tmp_path_factory):
    path = tmp_path_factory.mktemp("planted") / "planted_docs.py"
    path.write_text(PLANTED, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("planted_docs", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["planted_docs"] = module
    spec.loader.exec_module(module)
    yield module
    del sys.modules["planted_docs"]


def _problems_of(problems: list[str], name: str) -> list[str]:
    return [p for p in problems if p.split(":")[0] == f"planted.{name}"]


def test_the_checker_reports_a_wrong_documented_default(planted):
    problems = module_problems(planted, "planted")
    wrong = _problems_of(problems, "wrong_default")
    assert wrong == ["planted.wrong_default: x is documented 'default 0.1' but the "
                     "signature's default is 0.2",
                     "planted.wrong_default: hi is documented 'default 2.0' but the "
                     "signature's default is 1.0"], problems
    assert not _problems_of(problems, "right_default"), problems
    assert any("b is documented 'default 2.0'" in p
               for p in _problems_of(problems, "ExtraField")), problems


def test_the_checker_reports_a_deleted_raises_section(planted):
    problems = module_problems(planted, "planted")
    assert _problems_of(problems, "raises_undocumented") == [
        "planted.raises_undocumented: raises ValueError but has no Raises section"], problems
    assert _problems_of(problems, "validates_undocumented") == [
        "planted.validates_undocumented: raises ValueError but has no Raises section"], problems
    assert not _problems_of(problems, "raises_documented"), problems
    assert not _problems_of(problems, "validates_documented"), problems
    assert _problems_of(problems, "raises_in_a_local_function") == [
        "planted.raises_in_a_local_function: raises ZeroDivisionError but has no Raises "
        "section"], problems
    assert _problems_of(problems, "raises_other_type") == [
        "planted.raises_other_type: raises TypeError, which its Raises section does not "
        "name"], problems
    # a class whose __post_init__ calls a private method that raises; a property that raises
    assert _problems_of(problems, "ChecksInInit") == [
        "planted.ChecksInInit: raises ValueError but has no Raises section"], problems
    assert _problems_of(problems, "ChecksInInit.half") == [
        "planted.ChecksInInit.half: raises OverflowError but has no Raises section"], problems
    assert _problems_of(problems, "ChecksInInit.root") == [
        "planted.ChecksInInit.root: raises ArithmeticError but has no Raises section"], problems


def test_the_checker_reports_an_extra_documented_class_parameter(planted):
    problems = module_problems(planted, "planted")
    assert _problems_of(problems, "ExtraParameter") == [
        "planted.ExtraParameter: documents parameters ['c'], which the constructor does not "
        "take"], problems
    assert not _problems_of(problems, "RightParameters"), problems
    extra_field = _problems_of(problems, "ExtraField")
    assert ("planted.ExtraField: documents parameters ['c'], which the constructor does not "
            "take") in extra_field, problems
    assert ("planted.ExtraField: documents attributes ['ghost'], which it does not "
            "have") in extra_field, problems
    assert _problems_of(problems, "MissingField") == [
        "planted.MissingField: undocumented arguments ['b', 'computed']"], problems


def test_the_checker_reports_a_missing_example(planted):
    assert example_problems("planted.right_default", planted.right_default) == [
        "planted.right_default: no Examples section"]

    def prose_example() -> None:
        """Do nothing.

        Examples
        --------
        Call it and nothing happens.
        """

    def with_example() -> None:
        """Do nothing.

        Examples
        --------
        >>> with_example()
        """

    assert example_problems("prose_example", prose_example) == [
        "prose_example: its Examples section has no doctest (>>>) to run"]
    assert example_problems("with_example", with_example) == []
