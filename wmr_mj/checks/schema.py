"""Typed reading of plain YAML data into frozen dataclasses, with one error line per problem.

A dataclass's type hints are the schema: every public field is a key, its annotation the expected
type, its default the default. Supported annotations: bool, int, float (ints accepted), str,
``Literal[...]``, ``tuple[T, ...]`` and fixed ``tuple[T1, T2]`` (from YAML lists), ``X | None``,
nested dataclasses (from mappings), and ``Annotated[T, section]`` where ``section`` is any object
with a ``build(value, path, problems)`` method, such as a ``Catalog``: a section such as
``trajectory: {type: circle, radius: 2.0}`` names a catalog entry (a dataclass) and sets its
fields; keys common to every entry of a section belong to the catalog's ``common`` dataclass, and
``fixed`` entry fields are filled in by the caller (e.g. a seed) and may not be set in a file. Range checks live in each dataclass's ``__post_init__``
(a ``ValueError`` there becomes an error line for that section). Nothing is evaluated.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
import types
import typing
from typing import Annotated, Any, Callable, Literal, Protocol, get_args, get_origin, get_type_hints


Problems = list[tuple[str, str]]
# Infinity spelled as text (JSON has no infinity: summaries write it so); YAML's own .inf is a float.
INFINITIES = {".inf": math.inf, "-.inf": -math.inf, "inf": math.inf, "-inf": -math.inf}
# YAML 1.1 (PyYAML) reads a number with an exponent but no decimal point, e.g. 1e-6 (as JSON writes
# it), as a string.
_EXPONENT_NUMBER = re.compile(r"[-+]?[0-9]+[eE][-+]?[0-9]+")


class FieldErrors(ValueError):
    """Raised by a dataclass's ``__post_init__`` with one (field name, message) pair per problem."""

    def __init__(self, problems: Problems):
        super().__init__("; ".join(f"{name}: {msg}" for name, msg in problems))
        self.problems = problems


def check_fields(checks: list[tuple[str, bool, str]]) -> None:
    """Raise ``FieldErrors`` for every (field, ok, message) whose ``ok`` is False."""
    failed = [(name, msg) for name, ok, msg in checks if not ok]
    if failed:
        raise FieldErrors(failed)


class Section(Protocol):
    """A custom reader for one field (see ``Annotated`` above)."""

    def build(self, value: Any, path: str, problems: Problems) -> Any: ...


def public_fields(cls: type) -> list[dataclasses.Field]:
    """The fields of dataclass ``cls`` that a scenario may set (init fields not starting with '_')."""
    return [f for f in dataclasses.fields(cls) if f.init and not f.name.startswith("_")]


def describe(annotation: Any) -> str:
    """Human text for what an annotation expects."""
    origin = get_origin(annotation)
    if origin is Annotated:
        return getattr(annotation.__metadata__[0], "expects", "a mapping with a 'type' key")
    if isinstance(getattr(annotation, "expects", None), str):  # a value class that describes itself
        return annotation.expects
    if annotation is float:
        return "a number"
    if annotation is int:
        return "a whole number"
    if annotation is bool:
        return "true or false"
    if annotation is str:
        return "a string"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(annotation))
    if origin is tuple:
        args = get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list, each {describe(args[0])}"
        return f"a list of {len(args)} items ({', '.join(describe(a) for a in args)})"
    if origin in (typing.Union, types.UnionType):
        return " or ".join("null" if a is type(None) else describe(a) for a in get_args(annotation))
    if dataclasses.is_dataclass(annotation):
        return "a mapping"
    return str(annotation)


def shown(value: Any, width: int = 80) -> str:
    """``repr(value)`` cut to ``width`` characters, so that an error about a long value stays one short line."""
    text = repr(value)
    return text if len(text) <= width else text[: width - 4] + " ..."


def _scalar(kind: type, value: Any, allow_infinite: bool) -> Any:
    """``value`` as a bool, int, float or str, or None if it is not one (YAML's bools are not numbers)."""
    if isinstance(value, bool):
        return value if kind is bool else None
    if kind is int:
        return value if isinstance(value, int) else None
    if kind is float and allow_infinite and value in INFINITIES:
        return INFINITIES[value]
    if kind is float and isinstance(value, str) and _EXPONENT_NUMBER.fullmatch(value):
        value = float(value)
    if kind is float and isinstance(value, (int, float)):
        number = float(value)
        return number if math.isfinite(number) or (allow_infinite and not math.isnan(number)) else None
    return value if kind is str and isinstance(value, str) else None


def convert(annotation: Any, value: Any, path: str, problems: Problems, allow_infinite: bool = False) -> Any:
    """Convert YAML ``value`` to ``annotation``; append to ``problems`` and return None on failure.

    Floats must be finite unless ``allow_infinite`` (YAML ``.inf``: "never" or "none" where a field
    says so, e.g. a probe that is never switched off).
    """
    origin = get_origin(annotation)
    if origin is Annotated:
        return annotation.__metadata__[0].build(value, path, problems)

    def bad() -> None:
        problems.append((path, f"got {shown(value)} (expected {describe(annotation)})"))

    if origin in (typing.Union, types.UnionType):
        args = get_args(annotation)
        if value is None and type(None) in args:
            return None
        present = [a for a in args if a is not type(None)]
        if len(present) == 1 and (dataclasses.is_dataclass(present[0]) or get_origin(present[0]) is tuple):
            # A given optional section: its own problems name the fields inside it.
            return convert(present[0], value, path, problems, allow_infinite)
        for arg in args:
            if arg is type(None):
                continue
            trial: list[tuple[str, str]] = []
            converted = convert(arg, value, path, trial, allow_infinite)
            if not trial:
                return converted
        bad()
        return None
    if annotation in (bool, int, float, str):
        converted = _scalar(annotation, value, allow_infinite)
        if converted is None:
            bad()
        return converted
    if origin is Literal:
        if value in get_args(annotation) and type(value) in {type(a) for a in get_args(annotation)}:
            return value
        bad()
        return None
    if origin is tuple:
        args = get_args(annotation)
        if not isinstance(value, list):
            bad()
            return None
        if len(args) == 2 and args[1] is Ellipsis:
            items = [convert(args[0], v, f"{path}[{i}]", problems) for i, v in enumerate(value)]
        elif len(value) != len(args):
            bad()
            return None
        else:
            items = [convert(a, v, f"{path}[{i}]", problems) for i, (a, v) in enumerate(zip(args, value))]
        return tuple(items)
    if dataclasses.is_dataclass(annotation):
        return build(annotation, value, path, problems)
    raise TypeError(f"schema: unsupported annotation {annotation!r} at {path}")


def build(cls: type, data: Any, path: str, problems: Problems) -> Any:
    """Build dataclass ``cls`` from mapping ``data`` (None = all defaults); record problems.

    Returns the instance, or None if any problem was found inside it.
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        problems.append((path or "(top level)", f"got {shown(data)} (expected a mapping)"))
        return None
    hints = get_type_hints(cls, include_extras=True)
    known = {f.name: f for f in public_fields(cls)}
    before = len(problems)
    for key in data:
        if key not in known:
            where = f"{path}.{key}" if path else str(key)
            expected = ", ".join(known) if known else "no keys"
            problems.append((where, f"unknown key (expected one of: {expected})"))
    kwargs = {}
    for name, f in known.items():
        where = f"{path}.{name}" if path else name
        if name in data:
            default = f.default if isinstance(f.default, float) else None
            infinite = f.metadata.get("allow_infinite", default is not None and math.isinf(default))
            kwargs[name] = convert(hints[name], data[name], where, problems, infinite)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            problems.append((where, f"missing (expected {describe(hints[name])})"))
    failed = [name for name in kwargs if kwargs[name] is None and data[name] is not None]
    if failed or any(not msg.startswith("unknown key") for _, msg in problems[before:]):
        return None
    value = construct(cls, kwargs, path, problems)
    return value if len(problems) == before else None


def construct(cls: type, kwargs: dict[str, Any], path: str, problems: Problems) -> Any:
    """``cls(**kwargs)``, its ValueErrors recorded as problems (one per field for ``FieldErrors``)."""
    try:
        return cls(**kwargs)
    except FieldErrors as err:
        problems.extend((f"{path}.{name}" if path else name, msg) for name, msg in err.problems)
    except ValueError as err:
        problems.append(locate_error(cls, err, path))
    except ArithmeticError as err:  # overflow or division by zero of extreme values inside a check
        problems.append((path or "(top level)", f"cannot be computed from these values ({type(err).__name__}: "
                                                f"{err}; expected values of moderate size)"))
    return None


def locate_error(cls: type, err: ValueError, path: str) -> tuple[str, str]:
    """Attach a constructor's ValueError to the field its message starts with, if it names one.

    Constructors in wmr-mj word their errors ``name = value: expected ...`` or ``name: expected ...``
    (optionally prefixed, ``Class.name = ...``); such a message is reported at ``path.name``.
    """
    message = str(err)
    head = re.split(r" = |: ", message, maxsplit=1)[0]
    name = re.split(r"[\s.:]+", head.strip())[-1]
    if name in {f.name for f in public_fields(cls)}:
        return (f"{path}.{name}" if path else name, message)
    return (path or "(top level)", message)


def to_plain(obj: Any) -> Any:
    """The inverse of ``build``: a dataclass tree as plain dicts/lists (for summaries).

    Objects with a ``to_plain()`` method (catalog selections) describe themselves.
    """
    if hasattr(obj, "to_plain") and not isinstance(obj, type):
        return obj.to_plain()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in public_fields(type(obj))}
    if isinstance(obj, (tuple, list)):
        return [to_plain(v) for v in obj]
    return obj


@dataclass(frozen=True)
class Selection:
    """A resolved catalog section: the entry's name, its parameters, and the section's common keys."""

    type: str
    params: Any
    common: Any = None
    fixed: frozenset[str] = field(default_factory=frozenset, compare=False, repr=False)

    def to_plain(self) -> dict[str, Any]:
        """As written in a scenario file, every default filled in (fields the scenario fills in left out)."""
        out: dict[str, Any] = {"type": self.type}
        if self.common is not None:
            out.update(to_plain(self.common))
        out.update({k: v for k, v in to_plain(self.params).items() if k not in self.fixed})
        return out


@dataclass(frozen=True)
class Catalog:
    """The entries one section may choose from.

    Attributes
    ----------
    entries : type name -> parameter dataclass.
    default : type used when the section (or its ``type``) is absent.
    common : dataclass of keys shared by all entries, or None.
    fixed : entry fields the scenario fills in (not settable in a file).
    """

    entries: dict[str, type]
    default: str
    common: type | None = None
    fixed: frozenset[str] = field(default_factory=frozenset)

    def default_selection(self) -> "Selection":
        """The selection of an absent section: the default entry with its defaults."""
        return Selection(self.default, self.entries[self.default](), self.common() if self.common else None,
                         self.fixed)

    def build(self, value: Any, path: str, problems: Problems) -> "Selection | None":
        """Read one section; record problems and return None if there are any."""
        if value is None:
            value = {}
        if not isinstance(value, dict):
            problems.append((path, f"got {shown(value)} (expected a mapping with a 'type' key)"))
            return None
        kind = value.get("type", self.default)
        if not isinstance(kind, str) or kind not in self.entries:
            problems.append((f"{path}.type", f"got {shown(kind)} (expected one of: {', '.join(self.entries)})"))
            return None
        try:
            entry = self.entries[kind]
        except ValueError as err:  # a registered entry that cannot be loaded (a plug-in's import failed)
            problems.append((f"{path}.type", str(err)))
            return None
        common_names = {f.name for f in public_fields(self.common)} if self.common else set()
        entry_data, common_data = {}, {}
        for key, item in value.items():
            if key == "type":
                continue
            if key in self.fixed:
                problems.append((f"{path}.{key}", f"set by the scenario (expected {key} at the top level of the file)"))
            elif key in common_names:
                common_data[key] = item
            else:
                entry_data[key] = item
        before = len(problems)
        settable = _settable(entry, self.fixed)
        params = build(settable, entry_data, path, problems)
        common = build(self.common, common_data, path, problems) if self.common else None
        if len(problems) > before:
            return None
        if settable is not entry:
            params = construct(entry, {f.name: getattr(params, f.name) for f in public_fields(settable)}, path,
                               problems)
            if params is None:
                return None
        return Selection(kind, params, common, self.fixed)


def absolute_path(value: str, folder: Path) -> str:
    """``value`` if it is an absolute path, else ``folder / value``."""
    return value if Path(value).is_absolute() else str(folder / value)


def path_field(default: Any = None, resolve: Callable[[str, Path], str] = absolute_path) -> Any:
    """A dataclass field holding a file path: ``resolve_paths`` makes it absolute (``resolve(value, folder)``)."""
    return field(default=default, metadata={"resolve": resolve})


def resolve_paths(obj: Any, folder: Path, elsewhere: Callable[[str], Path | None] = lambda path: None,
                  path: str = "") -> Any:
    """``obj`` (a dataclass tree) with every ``path_field`` made absolute: relative to ``folder``, or to
    ``elsewhere(field.path)`` where that gives a folder (e.g. the working directory for ``--set`` values).

    The one rule of scenario files: a relative path means a file beside the scenario file.
    """
    if isinstance(obj, Selection):
        params = resolve_paths(obj.params, folder, elsewhere, path)
        return obj if params is obj.params else dataclasses.replace(obj, params=params)
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        return obj
    changes = {}
    for f in public_fields(type(obj)):
        value, where = getattr(obj, f.name), f"{path}.{f.name}" if path else f.name
        resolve = f.metadata.get("resolve")
        if resolve is not None and isinstance(value, str) and value:
            changed = resolve(value, elsewhere(where) or folder)
        else:
            changed = resolve_paths(value, folder, elsewhere, where)
        if changed is not value:
            changes[f.name] = changed
    return dataclasses.replace(obj, **changes) if changes else obj


def _settable(entry: type, fixed: frozenset[str]) -> type:
    """``entry`` without its ``fixed`` fields, so that the schema neither asks for nor accepts them."""
    if not fixed & {f.name for f in public_fields(entry)}:
        return entry
    keep = [(f.name, f.type, f) for f in dataclasses.fields(entry) if f.init and not f.name.startswith("_") and f.name not in fixed]
    shadow = dataclasses.make_dataclass(entry.__name__, keep, frozen=True)
    shadow.__module__ = entry.__module__
    return shadow


def signature_dataclass(func: Any, exclude: frozenset[str] = frozenset(), name: str | None = None) -> type:
    """A frozen dataclass whose fields are the keyword parameters of ``func`` (defaults and hints kept).

    Lets a constructor's own signature be the schema of its settings, so no list of parameters is
    written twice. Parameters in ``exclude`` (those the caller supplies, e.g. a model) are left out;
    every other parameter must have a default and a type hint.
    """
    hints = get_type_hints(func, include_extras=True)
    specs = []
    for param in inspect.signature(func).parameters.values():
        if param.name in ("self", *exclude):
            continue
        if param.default is inspect.Parameter.empty or param.name not in hints:
            raise TypeError(f"signature_dataclass: {func.__qualname__}({param.name}) needs a default and a type hint")
        default = param.default
        if isinstance(default, (list, dict, set)):
            raise TypeError(f"signature_dataclass: {func.__qualname__}({param.name}) has a mutable default")
        specs.append((param.name, hints[param.name], field(default=default)))
    cls = dataclasses.make_dataclass(name or f"{func.__qualname__.split('.')[0]}Settings", specs, frozen=True)
    cls.__module__ = __name__
    return cls


def attribute_docs(cls: type) -> dict[str, str]:
    """Field descriptions from the numpydoc ``Attributes`` section of ``cls``'s docstring.

    An entry is ``name : text`` (or ``a, b : text`` for several fields) with indented continuation lines.
    """
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):  # a subclass adds to (and may override) its bases' entries
        if dataclasses.is_dataclass(klass):
            docs.update(_own_attribute_docs(klass))
    return docs


def _own_attribute_docs(cls: type) -> dict[str, str]:
    doc = inspect.getdoc(cls) or ""
    if "Attributes\n----------" not in doc:
        return {}
    section = doc.split("Attributes\n----------", 1)[1]
    docs: dict[str, str] = {}
    current: list[str] = []
    for line in section.splitlines():
        if line and not line.startswith(" ") and " : " in line:
            names, _, text = line.partition(" : ")
            current = [n.strip() for n in names.split(",")]
            for name in current:
                docs[name] = text.strip()
        elif line.startswith(" ") and current:
            for name in current:
                docs[name] += " " + line.strip()
        elif not line.strip():
            continue
        else:
            break
    return docs
