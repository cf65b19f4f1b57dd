"""pipeline.registry: the passes, one line each, found complete from their modules.

:data:`PASSES` lists the pass modules in pipeline order (the order ``animtool passes`` and the
reference list them). Everything else comes from the module itself, by the pass protocol
(``CONTRIBUTING.md``): ``NAME`` (the pass is NAME with dashes: ``root_motion`` ->
``root-motion``; ``root_motion`` is accepted as an alias), the one dataclass whose name ends in
``Options`` (its :func:`~animtool.options.option` declarations are the options),
``run(asset, options) -> (Asset, report)``, and the optional hooks :data:`HOOKS`, looked up by
name. A module missing from the installation is listed in ``Registry.absent``; one that is
present but does not import cleanly raises :class:`RegistryError` whenever it is used or
listed, never skipped. Modules are imported when their pass is first used or listed.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import types
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any

from animtool.errors import AnimtoolError
from animtool.options import OptionSpec, declared_options
from animtool.pipeline.forms import RESERVED_KEYS, options_from_dataclass

if TYPE_CHECKING:
    from animtool.core.asset import Asset

__all__ = ["ENTRIES", "HOOKS", "PASSES", "PassEntry", "PassSpec", "Registry", "RegistryError",
           "registry"]

# One line per pass, in pipeline order.
PASSES: tuple[str, ...] = (
    "animtool.passes.normalize",
    "animtool.passes.clip",
    "animtool.passes.loop",
    "animtool.passes.merge",
    "animtool.passes.transition",
    "animtool.passes.blend",
    "animtool.passes.look_at",
    "animtool.passes.ik",
    "animtool.passes.foot_lock",
    "animtool.passes.root_motion",
    "animtool.passes.compress",
    "animtool.passes.retarget",
    "animtool.passes.ragdoll",
)

# Optional functions of a pass module (see PassSpec), and its optional constants.
HOOKS = ("report_lines", "summarize", "describe", "write_mode", "finish")
CONSTANTS = ("COMMAND_HELP", "PLOT")


class RegistryError(AnimtoolError):
    """A registered pass module is present but unusable (import error, no options class)."""

    exit_code = 1


@dataclass(frozen=True)
class PassSpec:
    """A registered pass, resolved: what the pipeline and the command need to run it.

    Hooks (``None`` when the module has none): ``write_mode(options)`` the writer's meshopt
    mode after this pass (``None``: plain); ``finish(before, after, report, roundtrip)`` the
    post-write check, returning ``(after, report, written)`` where ``written`` is the asset as
    read back; ``summarize(report_dict)`` the few figures a batch report keeps and
    ``describe(summary)`` them in one line; ``report_lines(report_dict)`` the command's text
    report. ``command_help``: the command's ``--help`` text (default: the module docstring's
    first line); ``plot``: ``"module:function"`` of the ``--plot`` picture.
    """

    name: str
    module: str
    options_class: type
    run: Callable[[Asset, Any], tuple[Asset, Any]]
    all_options: tuple[OptionSpec, ...]
    summary: str = ""
    aliases: tuple[str, ...] = ()
    write_mode: Callable[[Any], str | None] | None = None
    finish: Callable[..., tuple[Asset, Any, Asset]] | None = None
    summarize: Callable[[dict[str, Any]], dict[str, Any]] | None = None
    describe: Callable[[dict[str, Any]], str] | None = None
    report_lines: Callable[[dict[str, Any]], list[str]] | None = None
    command_help: str = ""
    plot: str = ""

    @property
    def options(self) -> tuple[OptionSpec, ...]:
        """The options a pipeline sets (``output`` options are command-line only)."""
        return tuple(o for o in self.all_options if o.pipeline_key)

    def option(self, key: str) -> OptionSpec | None:
        return next((o for o in self.options if o.key == key), None)

    @property
    def keys(self) -> list[str]:
        return [o.key for o in self.options]


def pass_name(module: str) -> str:
    """The pass (and command) name of a pass module path: its last part with dashes."""
    return module.rsplit(".", 1)[-1].replace("_", "-")


@dataclass(frozen=True)
class PassEntry:
    """One line of the registry: a pass module (and the name, when not the module's own).

    ``optional``: kept for callers that registered passes being written; every entry whose
    module is absent is listed in ``Registry.absent`` (a module path given as a string is an
    entry with the name :func:`pass_name` gives).
    """

    name: str
    module: str
    optional: bool = True

    @property
    def aliases(self) -> tuple[str, ...]:
        alias = self.name.replace("-", "_")
        return (alias,) if alias != self.name else ()

    def resolve(self) -> PassSpec:
        try:
            mod = importlib.import_module(self.module)
        except Exception as exc:
            raise RegistryError(f"pass {self.name}: module {self.module} failed to import: "
                                f"{type(exc).__name__}: {exc}") from exc
        cls = _options_class(self, mod)
        run = getattr(mod, "run", None)
        if not callable(run):
            raise RegistryError(f"pass {self.name}: {self.module} has no run(asset, options)")
        declared = getattr(mod, "NAME", None)
        if declared is not None and declared.replace("_", "-") != self.name:
            raise RegistryError(f"pass {self.name}: {self.module}.NAME is {declared!r}, "
                                f"expected {self.name.replace('-', '_')!r}")
        options = declared_options(cls) or options_from_dataclass(cls)
        _check_options(self, cls, options)
        doc = (mod.__doc__ or "").strip().splitlines()
        summary = doc[0].split(":", 1)[-1].strip() if doc else ""
        hooks = {h: getattr(mod, h) for h in HOOKS if callable(getattr(mod, h, None))}
        command_help = getattr(mod, "COMMAND_HELP", None) or (doc[0] if doc else self.name)
        return PassSpec(self.name, self.module, cls, run, tuple(options), summary,
                        self.aliases, command_help=command_help,
                        plot=getattr(mod, "PLOT", "") or "", **hooks)


def _options_class(entry: PassEntry, mod: types.ModuleType) -> type:
    found = [v for k, v in vars(mod).items() if k.endswith("Options") and
             isinstance(v, type) and dataclasses.is_dataclass(v) and
             v.__module__ == mod.__name__]
    if len(found) != 1:
        names = ", ".join(c.__name__ for c in found) or "none"
        raise RegistryError(f"pass {entry.name}: expected one options dataclass (a name "
                            f"ending in 'Options') in {entry.module}, found {names}")
    return found[0]


def _check_options(entry: PassEntry, cls: type, options: Iterable[OptionSpec]) -> None:
    fields = {f.name for f in dataclasses.fields(cls)}
    keys = [o.key for o in options]
    clash = sorted({k for k in keys if keys.count(k) > 1 or k in RESERVED_KEYS})
    if clash:
        raise RegistryError(f"pass {entry.name}: option key(s) {', '.join(clash)} are "
                            "reserved or repeated")
    bad = [o.key for o in options if o.field is not None and o.field not in fields]
    if bad:
        raise RegistryError(f"pass {entry.name}: option(s) {', '.join(bad)} name no field "
                            f"of {cls.__name__}")


class Registry:
    """Passes by name, in pipeline order (the order ``animtool passes`` lists them).

    ``modules``: pass module paths (or :class:`PassEntry` s), default :data:`PASSES`;
    ``extra``: more module paths after them (a pass outside animtool, a test's throw-away
    pass). An entry is registered when its module exists (``importlib.util.find_spec``);
    absent ones are listed in ``absent``.
    """

    def __init__(self, modules: Iterable[str | PassEntry] = PASSES,
                 extra: Iterable[str | PassEntry] = ()) -> None:
        self.entries: dict[str, PassEntry] = {}
        self.absent: list[PassEntry] = []
        self._aliases: dict[str, str] = {}
        self._specs: dict[str, PassSpec] = {}
        for item in (*modules, *extra):
            entry = item if isinstance(item, PassEntry) else PassEntry(pass_name(item), item)
            if _find_spec(entry.module) is None:
                self.absent.append(entry)
                continue
            if entry.name in self.entries:
                raise RegistryError(f"pass {entry.name} is registered twice")
            self.entries[entry.name] = entry
            for alias in entry.aliases:
                self._aliases[alias] = entry.name

    @property
    def names(self) -> list[str]:
        return list(self.entries)

    def module_of(self, name: str) -> str | None:
        """The module path of the pass ``name`` (no import)."""
        entry = self.entries.get(self._aliases.get(name, name))
        return None if entry is None else entry.module

    def get(self, name: str) -> PassSpec | None:
        """The pass called ``name`` (or an alias), imported on first use; ``None`` if unknown."""
        name = self._aliases.get(name, name)
        entry = self.entries.get(name)
        if entry is None:
            return None
        if name not in self._specs:
            self._specs[name] = entry.resolve()
        return self._specs[name]

    def __iter__(self) -> Iterator[PassSpec]:
        return iter([self.get(name) for name in self.entries])  # type: ignore[misc]


def _find_spec(module: str) -> Any:
    try:
        return importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None


# the registry's entries as PassEntry objects (the old name of the registry's table)
ENTRIES: tuple[PassEntry, ...] = tuple(PassEntry(pass_name(m), m) for m in PASSES)


@cache
def registry() -> Registry:
    """The registry of every pass in this installation (built once)."""
    return Registry(PASSES)
