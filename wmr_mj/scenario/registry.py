"""The controller registry: every controller type a scenario can name, built-in or someone else's code.

One mechanism for all: a type is a name, a factory ``factory(context) -> Controller`` (context:
``controllers.interface.ControllerContext``) and a settings dataclass (the section's keys, shown by
``wmr-mj schema``; None for a free ``params: {...}`` mapping). The built-in types are registered
with ``CONTROLLERS.register`` by ``wmr_mj.scenario.catalogs``; installed packages register theirs
under the entry-point group ``wmr_mj.controllers`` (the entry point names a ``ControllerType`` or a
bare factory, loaded when first needed); ``type: python`` loads a factory named in the scenario,
``factory: "pkg.module:make"`` or ``factory: "path/to/file.py:make"``.

A scenario that names code runs that code: importing a module or file executes it. ``loaded()``
lists what was loaded (the CLI prints it). Nothing here evaluates text from a scenario.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.metadata
import importlib.util
import math
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Callable, Sequence

from controllers.interface import Controller, ControllerContext
from wmr_mj.checks.schema import Problems, path_field
from wmr_mj.scenario.shipped_reference import ENTRY_POINT_GROUP

Factory = Callable[[ControllerContext], Controller]
_PROTOCOL = ("name", "tracking_offset", "signal_sizes", "fault", "reset", "__call__", "write_signals")
_loaded: list[str] = []


class Params(Mapping):
    """A read-only, hashable mapping of YAML values (a ``params: {...}`` section), nested ones included."""

    expects = "a mapping of settings (any string keys, YAML values)"

    def __init__(self, data: Mapping[str, Any]):
        self._data = {key: _frozen(value) for key, value in data.items()}

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(tuple(self._data.items()))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self._data) == dict(other)

    def __repr__(self) -> str:
        return f"Params({self._data!r})"

    def to_plain(self) -> dict[str, Any]:
        """As written in a scenario file."""
        return {key: _plain(value) for key, value in self._data.items()}


def _frozen(value: Any) -> Any:
    if isinstance(value, Mapping):
        return Params(value)
    if isinstance(value, (list, tuple)):
        return tuple(_frozen(v) for v in value)
    return value


def _plain(value: Any) -> Any:
    if isinstance(value, Params):
        return value.to_plain()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


class ParamsSection:
    """Schema reader of a free mapping (``Annotated[Params, ParamsSection()]``): string keys, YAML values."""

    expects = Params.expects

    def build(self, value: Any, path: str, problems: Problems) -> Params | None:
        if value is None:
            return Params({})
        if not isinstance(value, dict) or not all(isinstance(key, str) for key in value):
            problems.append((path, f"got {value!r} (expected a mapping with string keys)"))
            return None
        bad = [key for key, item in value.items() if isinstance(item, float) and not math.isfinite(item)]
        if bad:
            problems.append((f"{path}.{bad[0]}", f"got {value[bad[0]]!r} (expected a finite number)"))
            return None
        return Params(value)


def _absolute_factory(value: str, folder: Path) -> str:
    """A file-form factory spec with its file made absolute against ``folder``; a module spec as it is."""
    where, colon, name = value.rpartition(":")
    if colon and _is_file_spec(where) and not Path(where).is_absolute():
        return f"{folder / where}:{name}"
    return value


def _is_file_spec(where: str) -> bool:
    return where.endswith(".py") or "/" in where or "\\" in where


@dataclass(frozen=True)
class PluginSection:
    """A controller type registered without a settings class: its keys are a free mapping.

    Attributes
    ----------
    params : settings handed to the factory as ``context.params`` (a read-only mapping).
    """

    params: Annotated[Params, ParamsSection()] = dataclasses.field(default_factory=lambda: Params({}))


@dataclass(frozen=True)
class PythonSection:
    """Your own controller (``docs/own_controller.md``): a factory in your code. A scenario naming code runs it.

    Attributes
    ----------
    factory : ``"package.module:function"`` (importable by the Python running wmr-mj) or
        ``"path/to/file.py:function"`` (relative to the scenario file's folder); called with a
        ``controllers.interface.ControllerContext``, it returns a ``Controller``.
    params : settings handed to the factory as ``context.params`` (a read-only mapping).
    """

    factory: str = path_field(default=dataclasses.MISSING, resolve=_absolute_factory)
    params: Annotated[Params, ParamsSection()] = dataclasses.field(default_factory=lambda: Params({}))

    def __post_init__(self) -> None:
        where, colon, name = self.factory.rpartition(":")
        if not (colon and where and name.isidentifier()):
            raise ValueError(f"factory = {self.factory!r}: expected 'package.module:function' or "
                             "'path/to/file.py:function'")


@dataclass(frozen=True)
class ControllerType:
    """One registered controller type.

    Attributes
    ----------
    factory : ``factory(context) -> Controller``, ``context`` a ``controllers.interface.ControllerContext``.
    settings : frozen dataclass of the section's keys (numpydoc ``Attributes`` document them in
        ``wmr-mj schema``), or None for a free ``params: {...}`` mapping.
    description : one line for ``wmr-mj list --controllers``.
    origin : where it comes from ("built-in", or the entry point and distribution).
    batch_factory : ``batch_factory(contexts) -> BatchController`` (``controllers.batch``), one
        controller over the cells of a batch from their contexts (the built-in types:
        ``controllers.wmr.batch.batch_factory``); None: the batch calls one ``factory`` controller
        per cell (``wmr_mj.run.batch.per_cell``).
    """

    factory: Factory
    settings: type | None = None
    description: str = ""
    origin: str = "built-in"
    batch_factory: Callable[[Sequence[ControllerContext]], Any] | None = None


class ControllerRegistry(Mapping):
    """Controller types by name, as a mapping name -> settings dataclass (what a ``Catalog`` reads).

    Built-in types are registered at import; entry points of ``wmr_mj.controllers`` are listed on
    first use and loaded when their type is first needed. A type that cannot be loaded raises
    ``ValueError`` (one line, for the scenario's ``controller.type``).
    """

    def __init__(self, group: str = ENTRY_POINT_GROUP):
        self._group = group
        self._types: dict[str, ControllerType] = {}
        self._pending: dict[str, importlib.metadata.EntryPoint] = {}
        self._broken: dict[str, str] = {}
        self._discovered = False

    def register(self, name: str, factory: Factory, settings: type | None = None, description: str = "",
                 origin: str = "built-in",
                 batch_factory: Callable[[Sequence[ControllerContext]], Any] | None = None) -> None:
        """Make ``type: name`` available in scenario files (see ``ControllerType``)."""
        if not name.isidentifier():
            raise ValueError(f"name = {name!r}: expected an identifier")
        if name in self._types:
            raise ValueError(f"name = {name!r}: already registered ({self._types[name].origin})")
        if not callable(factory):
            raise ValueError(f"factory = {factory!r}: expected a callable factory(context) -> Controller")
        if settings is not None and not dataclasses.is_dataclass(settings):
            raise ValueError(f"settings = {settings!r}: expected a dataclass or None")
        if batch_factory is not None and not callable(batch_factory):
            raise ValueError(f"batch_factory = {batch_factory!r}: expected a callable batch_factory(contexts) or None")
        self._types[name] = ControllerType(factory, settings, description, origin, batch_factory)

    def entry(self, name: str) -> ControllerType:
        """The registered type ``name`` (loading its entry point if need be); KeyError or ValueError."""
        self._discover()
        if name in self._pending:
            self._load_entry_point(name)
        if name in self._broken:
            raise ValueError(self._broken[name])
        return self._types[name]

    def __getitem__(self, name: str) -> type:
        entry = self.entry(name)
        return entry.settings if entry.settings is not None else PluginSection

    def __iter__(self) -> Iterator[str]:
        self._discover()
        return iter([*self._types, *(n for n in self._pending if n not in self._types), *self._broken])

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def __contains__(self, name: object) -> bool:
        self._discover()
        return name in self._types or name in self._pending or name in self._broken

    def rows(self) -> list[tuple[str, str, str]]:
        """(name, origin, description or the reason it cannot be loaded) of every type, loading them all."""
        rows = []
        for name in list(self):
            try:
                entry = self.entry(name)
            except ValueError as err:
                rows.append((name, "entry point", f"CANNOT BE LOADED: {err}"))
                continue
            rows.append((name, entry.origin, entry.description))
        return rows

    def _discover(self) -> None:
        if self._discovered:
            return
        self._discovered = True
        for point in importlib.metadata.entry_points(group=self._group):
            if point.name in self._types:
                continue  # a built-in keeps its name; ``wmr-mj list --controllers`` shows the built-in
            self._pending[point.name] = point

    def _load_entry_point(self, name: str) -> None:
        point = self._pending.pop(name)
        dist = getattr(point, "dist", None)
        origin = f"entry point {name} = {point.value}" + (f" ({dist.name} {dist.version})" if dist else "")
        try:
            target = point.load()
        except Exception as err:  # noqa: BLE001 - someone else's import: any failure is one line
            self._broken[name] = f"{origin}: import failed ({type(err).__name__}: {err}; expected an importable object)"
            return
        _loaded.append(f"controller.type = {name}: {origin}")
        if isinstance(target, ControllerType):
            try:
                self.register(name, target.factory, target.settings, target.description, origin, target.batch_factory)
            except ValueError as err:
                self._broken[name] = f"{origin}: {err}"
        elif callable(target):
            self.register(name, target, None, (getattr(target, "__doc__", "") or "").strip().split("\n")[0], origin)
        else:
            self._broken[name] = (f"{origin}: names {target!r} (expected a wmr_mj.scenario.registry.ControllerType "
                                  "or a factory(context) -> Controller)")


CONTROLLERS = ControllerRegistry()


def loaded() -> list[str]:
    """What external code has been loaded for controllers so far, one line each (in load order)."""
    return list(_loaded)


def python_factory(context: ControllerContext) -> Controller:
    """The factory of ``type: python``: load ``context.params``' factory and call it with the user's params."""
    section: PythonSection = context.params
    make = load_factory(section.factory)
    return call_factory(make, dataclasses.replace(context, params=section.params), f"factory = {section.factory!r}")


def load_factory(spec: str) -> Factory:
    """The callable ``spec`` names (``"pkg.module:name"`` or ``"/abs/file.py:name"``); ValueError, one line."""
    where, _, name = spec.rpartition(":")
    if _is_file_spec(where):
        module = _import_file(Path(where))
    else:
        module = _import_module(where)
    if not hasattr(module, name):
        public = sorted(n for n, v in vars(module).items() if callable(v) and not n.startswith("_"))
        raise ValueError(f"factory = {spec!r}: {where} has no {name!r} (expected one of its callables: "
                         f"{', '.join(public) or 'none'})")
    make = getattr(module, name)
    if not callable(make):
        raise ValueError(f"factory = {spec!r}: {name} is a {type(make).__name__}, not callable (expected a "
                         "function factory(context) -> Controller)")
    return make


def _import_file(path: Path) -> Any:
    if not path.is_file():
        raise ValueError(f"factory = '{path}': no such file (expected a Python file; relative paths are relative "
                         "to the scenario file's folder)")
    resolved = path.resolve()
    module_name = f"wmr_mj_user_{resolved.stem}_{hashlib.sha256(str(resolved).encode()).hexdigest()[:10]}"
    if module_name in sys.modules:
        return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(module_name, resolved)
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as err:  # noqa: BLE001 - the user's module: any failure is one line
        del sys.modules[module_name]
        raise ValueError(f"factory = '{path}': importing it raised {type(err).__name__}: {err} "
                         "(expected a module that imports cleanly)") from None
    _loaded.append(f"controller.factory: file {resolved}")
    return module


def _import_module(name: str) -> Any:
    already = name in sys.modules
    try:
        found = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        found = None
    if found is None:
        raise ValueError(f"factory = '{name}': no module of that name (expected a module importable by "
                         f"{sys.executable}, or a path ending in .py)")
    try:
        module = importlib.import_module(name)
    except (Exception, SystemExit) as err:  # noqa: BLE001 - the user's module: any failure is one line
        raise ValueError(f"factory = '{name}': importing it raised {type(err).__name__}: {err} "
                         "(expected a module that imports cleanly)") from None
    if not already:
        _loaded.append(f"controller.factory: module {name} from {getattr(module, '__file__', '?')}")
    return module


def call_factory(make: Factory, context: ControllerContext, label: str) -> Controller:
    """``make(context)``, checked against the ``Controller`` protocol; ValueError starting with ``label``, one line."""
    try:
        controller = make(context)
    except (Exception, SystemExit) as err:  # noqa: BLE001 - the user's factory: any failure (sys.exit too) is one line
        raise ValueError(f"{label}: calling it raised {type(err).__name__}: {err} "
                         "(expected it to return a Controller)") from None
    problem = protocol_problem(controller)
    if problem:
        raise ValueError(f"{label}: returned {type(controller).__name__} {problem}")
    return controller


def protocol_problem(controller: Any) -> str:
    """What keeps ``controller`` from being a ``controllers.interface.Controller`` ("" if nothing)."""
    expected = ("(expected a controllers.interface.Controller: name, tracking_offset, signal_sizes, fault, "
                "reset, __call__, write_signals)")
    missing = [a for a in _PROTOCOL if not hasattr(controller, a)]
    if missing:
        return f"without {', '.join(missing)} {expected}"
    if not all(callable(getattr(controller, a)) for a in ("reset", "__call__", "write_signals")):
        return f"whose reset, __call__ or write_signals is not callable {expected}"
    if not isinstance(controller.name, str):
        return f"with name {controller.name!r} {expected[:-1]}; name a string)"
    offset = controller.tracking_offset
    if isinstance(offset, bool) or not isinstance(offset, (int, float)) or not math.isfinite(offset):
        return f"with tracking_offset {offset!r} {expected[:-1]}; tracking_offset a finite number [m])"
    sizes = controller.signal_sizes
    if not (isinstance(sizes, Mapping) and all(isinstance(k, str) and isinstance(v, int) and not isinstance(v, bool)
                                               and v >= 0 for k, v in sizes.items())):
        return f"with signal_sizes {sizes!r} {expected[:-1]}; signal_sizes a mapping of name -> length >= 0)"
    return ""
