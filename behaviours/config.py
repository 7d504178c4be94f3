"""Behaviour trees as configuration: a TOML file names the behaviours, their order, flags and
parameters.

The format (the default tree, ``tribots/data/default-tree.toml``, is an example)::

    [tree]                          # the root: an arbitrator
    name = "ball"                   # its name (default "root")
    type = "priority"               # its type (default "priority")
    options = ["intercept", "stop"] # its options, highest priority first

    [defaults]                      # given to every behaviour of the tree that takes them
    v_max = 2.5

    [behaviours.intercept]          # one table per behaviour, named as in an options list
    type = "priority"               # a registered type (built-in or plug-in)
    options = ["learned", "catch"]  # arbitrators only
    non_interruptible = false       # a flag of the behaviour in its parent's list

    [behaviours.learned]
    type = "learned_intercept"
    policy = "package:intercept-lattice.policy"   # any other key is a parameter

A name in an options list without a table of its own is a behaviour of the type of that
name with its default parameters (``"stop"``). Every name appears once in the tree; tables
the tree does not use, unknown parameters, parameters of the wrong type or out of range are
errors, each reported as one :class:`ConfigError` line naming the file and the table. A
parameter annotated ``Path`` takes a string: ``package:NAME`` is a file shipped in
``tribots/data``, a relative path is relative to the tree file's folder.
"""

import inspect
import math
import tomllib
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from behaviours.base import Behaviour, resolve_path
from behaviours.params import is_nonnegative
from behaviours.registry import BehaviourType, UnknownBehaviour, behaviour_types, get_type

__all__ = [
    "DEFAULT_TREE",
    "ConfigError",
    "Node",
    "TreeConfig",
    "load_config",
    "load_tree",
    "loads_config",
]

DEFAULT_TREE = "package:default-tree.toml"
"""The tree shipped with the package."""

MAX_TREE_BYTES = 1 << 20
"""The largest tree file read (a tree of 10,000 behaviours takes about 300 kB)."""
MAX_DEPTH = 64
"""The most levels a tree may have, root and leaves included (the default tree has 3)."""

FLAGS = ("non_interruptible",)
"""Keys of a behaviour table that are flags of its place in any parent, not parameters; an
arbitrator type says which more it takes in its ``OPTION_FLAGS`` (``fallback``,
``hold_out``; a cost arbitrator's ``cost``, a random one's ``weight``)."""
RESERVED = ("type", "options", *FLAGS)


def option_flags(factory: object) -> dict[str, type]:
    """The flags an arbitrator type takes for its options (name -> type)."""
    flags = getattr(factory, "OPTION_FLAGS", None)
    return dict(flags) if isinstance(flags, dict) else {f: bool for f in FLAGS}


def _check_flag(kind: type, value: object) -> str | None:
    """None if ``value`` fits a flag of type ``kind``, else what it must be."""
    if kind is bool:
        return None if isinstance(value, bool) else "true or false"
    if kind is float:
        return None if is_nonnegative(value) else "a number >= 0"
    if kind is str:
        return None if isinstance(value, str) and value else "a non-empty string"
    if isinstance(kind, tuple):  # e.g. (float, str): a number or a name
        for k in kind:
            if _check_flag(k, value) is None:
                return None
        return " or ".join(filter(None, (_check_flag(k, None) for k in kind)))
    return None


class ConfigError(ValueError):
    """A tree file that cannot be used; the message (one line) says where and why."""


@dataclass
class Node:
    """One behaviour of a parsed tree: its name, type, parameters, flags and options."""

    name: str
    type: str
    params: dict[str, object] = field(default_factory=dict)
    options: list["Node"] = field(default_factory=list)
    non_interruptible: bool = False
    where: str = ""
    """The table it comes from, for messages (``[behaviours.catch]``)."""
    flags: dict[str, object] = field(default_factory=dict)
    """Its flags in the parent's list besides ``non_interruptible`` (fallback, cost ...)."""

    def walk(self):
        yield self
        for o in self.options:
            yield from o.walk()


def _hints(factory: Callable) -> dict[str, object]:
    target = factory.__init__ if isinstance(factory, type) else factory
    try:
        return typing.get_type_hints(target)
    except Exception:  # unresolvable string annotations: take no type, check nothing
        return {}


def _convert(annotation: object, value: object, base: Path | None) -> object:
    """``value`` as the annotation wants it; raise TypeError if it cannot be."""
    if annotation is inspect.Parameter.empty or annotation is typing.Any:
        return value
    origin = typing.get_origin(annotation)
    if origin is typing.Union or origin is types.UnionType:
        args = typing.get_args(annotation)
        if Path in args and isinstance(value, str):  # a path wins over str: resolve it
            return _convert(Path, value, base)
        for a in args:
            try:
                return _convert(a, value, base)
            except TypeError:
                pass
        raise TypeError(_expected(annotation, value))
    if annotation is bool:
        if isinstance(value, bool):
            return value
    elif annotation is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif annotation is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise TypeError(f"a finite number, got {value!r}")
            return float(value)
    elif annotation is str:
        if isinstance(value, str):
            return value
    elif annotation is Path:
        if isinstance(value, str):
            try:
                return resolve_path(value, base)
            except ValueError as e:
                raise TypeError(str(e)) from None
    elif origin in (list, tuple) or annotation in (list, tuple):
        if isinstance(value, list):
            return value if (origin or annotation) is list else tuple(value)
    elif annotation is type(None):
        pass
    elif isinstance(annotation, type):
        if isinstance(value, annotation):
            return value
    else:
        return value
    raise TypeError(_expected(annotation, value))


def _type_name(a: object) -> str:
    names = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}
    if a in names:
        return names[a]
    if a is Path:
        return "a path (string)"
    if typing.get_origin(a) in (typing.Union, types.UnionType):
        return " or ".join(_type_name(x) for x in typing.get_args(a) if x is not type(None))
    return getattr(a, "__name__", str(a))


def _expected(annotation: object, value: object) -> str:
    return f"{_type_name(annotation)}, got {value!r} ({_toml_type(value)})"


def _toml_type(v: object) -> str:
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, int):
        return "integer"
    if isinstance(v, float):
        return "float"
    if isinstance(v, str):
        return "string"
    if isinstance(v, list):
        return "array"
    if isinstance(v, dict):
        return "table"
    return type(v).__name__


@dataclass
class TreeConfig:
    """A parsed and checked tree file; :meth:`build` makes a fresh tree of behaviours."""

    root: Node
    defaults: dict[str, object]
    source: str
    """The file it was read from (or ``<string>``), for messages."""
    base: Path | None
    """The folder relative paths in it are relative to."""
    types: dict[str, BehaviourType]

    def build(self, defaults: Mapping[str, object] | None = None) -> Behaviour:
        """A new tree: fresh behaviour instances (each tree keeps its own state).

        ``defaults`` add to (and override) the file's ``[defaults]``: a runner can give every
        behaviour that takes ``v_max`` the robot's, say. A behaviour's own table wins over
        both. Raises :class:`ConfigError` when a behaviour refuses its parameters.
        """
        merged = {**self.defaults, **(defaults or {})}
        return self._build(self.root, merged)

    def _build(self, node: Node, defaults: Mapping[str, object]) -> Behaviour:
        bt = self.types[node.type]
        factory = bt.load()
        hints = _hints(factory)
        params = {p.name: p for p in bt.params()}
        kwargs: dict[str, object] = {}
        for k, v in defaults.items():
            if k in params and k not in node.params:
                kwargs[k] = self._value(node, bt, k, v, hints.get(k, params[k].annotation))
        for k, v in node.params.items():
            kwargs[k] = self._value(node, bt, k, v, hints.get(k, params[k].annotation))
        missing = [p.name for p in params.values() if p.required and p.name not in kwargs]
        if missing:
            raise self._error(node, f"{node.type} needs the parameter(s) {', '.join(missing)}")
        if node.options:
            children = [(self._build(o, defaults), o) for o in node.options]
            kwargs["options"] = []
        try:
            b = factory(name=node.name, **kwargs)
        except (ValueError, TypeError, OSError) as e:
            raise self._error(node, f"{node.type}: {e}") from None
        if not isinstance(b, Behaviour):
            raise self._error(
                node, f"{bt.target} made a {type(b).__name__}, not a behaviours.Behaviour"
            )
        if node.options:
            if not hasattr(b, "add"):
                raise self._error(node, f"{node.type} takes options but has no add()")
            for child, o in children:
                try:
                    b.add(child, non_interruptible=o.non_interruptible, **o.flags)
                except (ValueError, TypeError) as e:
                    raise self._error(o, f"as an option of {node.name!r}: {e}") from None
        return b

    def _value(self, node: Node, bt: BehaviourType, key: str, value: object, ann: object):
        try:
            return _convert(ann, value, self.base)
        except TypeError as e:
            raise self._error(node, f"parameter {key!r} of {bt.name} must be {e}") from None

    def _error(self, node: Node, msg: str) -> ConfigError:
        return ConfigError(f"{self.source}: {node.where}: {msg}")


def load_config(path: str | Path | None = None) -> TreeConfig:
    """Read and check a tree file (default: the shipped default tree)."""
    p = resolve_path(path if path is not None else DEFAULT_TREE)
    try:
        with open(p, "rb") as f:
            data = f.read(MAX_TREE_BYTES + 1)  # never more: /dev/zero is a file too
    except OSError as e:
        raise ConfigError(f"{p}: cannot read the tree file: {e.strerror or e}") from None
    if len(data) > MAX_TREE_BYTES:
        raise ConfigError(f"{p}: the tree file is larger than {MAX_TREE_BYTES} bytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{p}: the tree file is not UTF-8 text: {e}") from None
    return loads_config(text, source=str(p), base=p.parent)


def load_tree(path: str | Path | None = None, defaults: Mapping[str, object] | None = None):
    """Read a tree file and build its tree (see :meth:`TreeConfig.build`)."""
    return load_config(path).build(defaults)


def loads_config(
    text: str,
    source: str = "<string>",
    base: Path | None = None,
    types_: dict[str, BehaviourType] | None = None,
) -> TreeConfig:
    """Parse and check a tree given as TOML text; also builds it once, so that every
    parameter a behaviour refuses is reported now rather than at first use."""
    if len(text) > MAX_TREE_BYTES:
        raise ConfigError(f"{source}: the tree is larger than {MAX_TREE_BYTES} characters")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{source}: not valid TOML: {e}") from None
    except RecursionError:
        raise ConfigError(f"{source}: not usable TOML: arrays or tables nested too deep") from None
    types_ = behaviour_types() if types_ is None else types_

    def err(where: str, msg: str) -> ConfigError:
        return ConfigError(f"{source}: {where}: {msg}")

    extra = sorted(set(data) - {"tree", "defaults", "behaviours"})
    if extra:
        raise err(
            f"[{extra[0]}]",
            "unknown table; a tree file has [tree], [defaults] and [behaviours.NAME] tables",
        )
    tree = data.get("tree")
    if not isinstance(tree, dict):
        raise err("[tree]", "missing: the tree file needs a [tree] table with its options")
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict):
        raise err("[defaults]", "must be a table of parameters")
    tables = data.get("behaviours", {})
    if not isinstance(tables, dict):
        raise err("[behaviours]", "must hold one table per behaviour, [behaviours.NAME]")
    for n, t in tables.items():
        if not isinstance(t, dict):
            raise err(f"[behaviours.{n}]", f"must be a table, got {_toml_type(t)}")

    used: set[str] = set()

    def node(
        name: str, table: dict, where: str, parents: tuple[str, ...], pflags: dict | None = None
    ) -> Node:
        tname = table.get("type", name if where != "[tree]" else "priority")
        if not isinstance(tname, str):
            raise err(where, f"'type' must be a string, got {tname!r}")
        try:
            bt = get_type(tname, types_)
        except UnknownBehaviour as e:
            hint = ""
            if "type" not in table and where.startswith("[behaviours."):
                hint = " (no 'type' given, so the table's name is taken as its type)"
            elif "type" not in table:
                hint = f" (no [behaviours.{name}] table, so the name is taken as a type)"
            raise err(where, f"{e}{hint}") from None
        try:
            composite = bt.composite
            params = {p.name for p in bt.params()}
        except ImportError as e:
            raise err(
                where, f"behaviour type {tname!r} ({bt.source}) cannot be used: {e}"
            ) from None
        flag = table.get("non_interruptible", False)
        if not isinstance(flag, bool):
            raise err(where, f"'non_interruptible' must be true or false, got {flag!r}")
        if flag and where == "[tree]":
            raise err(where, "the root has no parent: 'non_interruptible' means nothing here")
        pflags = pflags or {}
        flags = {}
        for k, kind in pflags.items():
            if k in FLAGS or k not in table:
                continue
            must = _check_flag(kind, table[k])
            if must is not None:
                raise err(where, f"{k!r} must be {must}, got {table[k]!r}")
            flags[k] = table[k]
        unknown = sorted(set(table) - set(RESERVED) - set(pflags) - params)
        if unknown:
            takes = ", ".join(sorted(params)) or "no parameters"
            raise err(
                where,
                f"unknown parameter {unknown[0]!r} for behaviour type {tname!r} (it takes: "
                f"{takes}; and the keys "
                f"{', '.join([*RESERVED, *(k for k in pflags if k not in RESERVED)])})",
            )
        n = Node(
            name,
            tname,
            {k: v for k, v in table.items() if k not in RESERVED and k not in pflags},
            [],
            flag,
            where,
            flags,
        )
        opts = table.get("options")
        if composite:
            if opts is None:
                raise err(where, f"{tname} is an arbitrator: give its 'options', a list of names")
            if not isinstance(opts, list) or not all(isinstance(o, str) for o in opts):
                raise err(where, "'options' must be a list of behaviour names (strings)")
            if not opts:
                raise err(where, "'options' is empty: an arbitrator needs at least one option")
            if len(parents) + 1 >= MAX_DEPTH:
                raise err(where, f"the tree is deeper than {MAX_DEPTH} levels (root to leaf)")
            for o in opts:
                if o in parents or o == name:
                    raise err(where, f"option {o!r} contains itself (a cycle)")
                if o in used:
                    raise err(
                        where,
                        f"behaviour {o!r} is used twice; each behaviour has one place in the "
                        "tree (define a second table with another name)",
                    )
                used.add(o)
                sub = tables.get(o, {})
                n.options.append(
                    node(o, sub, f"[behaviours.{o}]", (*parents, name), option_flags(bt.load()))
                )
        elif opts is not None:
            raise err(where, f"{tname} is not an arbitrator: it takes no 'options'")
        return n

    rname = tree.get("name", "root")
    if not isinstance(rname, str) or not rname:
        raise err("[tree]", f"'name' must be a non-empty string, got {rname!r}")
    if rname in tables:
        raise err("[tree]", f"the root's name {rname!r} is also a [behaviours.{rname}] table")
    tree_table = {k: v for k, v in tree.items() if k != "name"}
    if "options" not in tree_table:
        raise err("[tree]", "needs 'options': the root's behaviours, highest priority first")
    used.add(rname)
    root = node(rname, tree_table, "[tree]", ())
    unused = sorted(set(tables) - used)
    if unused:
        raise err(
            f"[behaviours.{unused[0]}]",
            "defined but not in the tree (name it in an 'options' list, or remove it)",
        )
    all_params = set()
    for nd in root.walk():
        all_params |= {p.name for p in types_[nd.type].params()}
    for k in defaults:
        if k not in all_params:
            raise err("[defaults]", f"{k!r} is a parameter of no behaviour in the tree")
    cfg = TreeConfig(root, dict(defaults), source, base, types_)
    cfg.build()
    return cfg
