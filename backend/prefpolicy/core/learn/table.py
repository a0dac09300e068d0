"""One declarative table of a run's settings: each field of
:class:`~prefpolicy.core.learn.config.LearnerConfig` is declared once, with
:func:`setting`, as its type, default, the values it may take, the range a session
accepts, the methods that read it and its description; :func:`validate` checks a config
against the table, in one place.

The rest is derived from it: the config's docstring (:func:`docstring`), what a stored
config without a setting is read with (:func:`stored_values`), the service's ranges
(:func:`session_ranges`, in :mod:`prefpolicy.service.bounds`) and the API's schema of a
session's ``settings``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator
from dataclasses import MISSING, Field, dataclass, field, fields
from typing import Any

__all__ = ["ABSENT", "KINDS", "Setting", "docstring", "plain_text", "reads", "session_ranges",
           "setting", "specs", "stored_values", "validate"]

# What a setting holds: one of a few names, an integer, a number, or a structure that
# its own check (a cross-field check of the config) validates.
KINDS = ("choice", "integer", "number", "structure")
Bound = float | int | None


class _Absent:
    def __repr__(self) -> str:
        return "ABSENT"


# A setting's ``stored`` where a stored config without it reads as the default.
ABSENT: Any = _Absent()


@dataclass(frozen=True)
class Setting:
    """A setting of the table (see the module docstring).

    Attributes
    ----------
    name, kind, default, doc
        The field's name, one of ``KINDS``, its default (``factory()`` where it is a
        mapping) and its description (reStructuredText, one paragraph or more).
    type : str
        How the docstring names its type.
    choices : tuple
        A choice's values.
    valid : (low, high)
        The values any run accepts (None: unbounded), ``open_low``: low excluded.
    limit : (low, high) or None
        The narrower range a session accepts (the service's; None: only ``valid``).
    optional : bool
        None is a value (the method's default, or the feature off).
    methods : tuple of str or None
        The methods that read it (None: every method).  Where ``needs`` is given, any
        other method refuses a value other than the default: ``needs`` says what it
        needs, ``otherwise`` what the method does instead.
    stored : object
        What a config stored before the setting existed is read with (``ABSENT``:
        the default).
    label : str or None
        How a refusal names an unknown choice ("unknown method …"), else by name.
    """

    name: str
    kind: str
    default: Any
    doc: str
    type: str = ""
    choices: tuple[Any, ...] = ()
    valid: tuple[Bound, Bound] = (None, None)
    open_low: bool = False
    limit: tuple[float, float] | None = None
    limit_open_low: bool = False
    optional: bool = False
    methods: tuple[str, ...] | None = None
    needs: str = ""
    otherwise: str = ""
    stored: Any = ABSENT
    label: str | None = None
    factory: Callable[[], Any] | None = None


def setting(default: Any = MISSING, *, kind: str, doc: str, factory: Callable[[], Any] | None
            = None, **spec: Any) -> Any:
    """A dataclass field declared as a :class:`Setting` (its name comes from the field)."""
    assert kind in KINDS, kind
    meta = {"setting": dict(kind=kind, default=default, doc=doc, factory=factory, **spec)}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def specs(config_class: type) -> dict[str, Setting]:
    """The table of a config class: each field's :class:`Setting`, in field order."""
    out = {}
    for f in fields(config_class):
        out[f.name] = _spec(f)
    return out


def _spec(f: Field[Any]) -> Setting:
    meta = dict(f.metadata["setting"])
    if meta["default"] is MISSING and meta["factory"] is not None:
        meta["default"] = meta["factory"]()
    return Setting(name=f.name, **meta)


def stored_values(config_class: type) -> dict[str, Any]:
    """What a stored config without each setting is read with, where that is not the
    setting's default: it was stored before the setting existed."""
    return {name: s.stored for name, s in specs(config_class).items()
            if s.stored is not ABSENT}


def reads(config: Any, name: str) -> bool:
    """Whether ``config``'s method reads setting ``name`` (the table's ``methods``)."""
    methods = specs(type(config))[name].methods
    return methods is None or config.method in methods


def session_ranges(config_class: type) -> Iterator[tuple[str, float, float, bool]]:
    """(name, low, high, low excluded) of every number a session's settings may send."""
    for name, s in specs(config_class).items():
        if s.limit is not None:
            yield name, s.limit[0], s.limit[1], s.limit_open_low


# ---------------------------------------------------------------------- validation
def validate(config: Any, cross: tuple[Callable[[Any], None], ...] = ()) -> None:
    """Check every setting of ``config`` against its class's table, then the methods
    that read it, then the ``cross``-field checks; raise ValueError naming the first
    problem."""
    table = specs(type(config))
    for name, s in table.items():
        _check_value(s, getattr(config, name))
    method = getattr(config, "method", None)
    for name, s in table.items():
        value = getattr(config, name)
        if s.needs and s.methods is not None and method not in s.methods \
                and value != s.default:
            raise ValueError(f"{name}={value} needs {s.needs}; {method} {s.otherwise}")
    for check in cross:
        check(config)


def _check_value(s: Setting, value: Any) -> None:
    if value is None and s.optional:
        return
    if s.kind == "choice":
        if isinstance(value, bool) and not any(isinstance(c, bool) for c in s.choices) \
                or value not in s.choices:
            listed = ", ".join(map(str, s.choices))
            if s.label:
                raise ValueError(f"unknown {s.label} {value!r}; expected one of {listed}")
            raise ValueError(f"{s.name} must be one of {listed}, got {value!r}")
    elif s.kind in ("integer", "number"):
        integer = s.kind == "integer"
        if isinstance(value, bool) or not isinstance(value, int if integer else (int, float)) \
                or not math.isfinite(value) or not _within(value, s.valid, s.open_low):
            raise ValueError(f"{s.name} must be {describe_range(s)}, got {value!r}")


def _within(value: float, bounds: tuple[Bound, Bound], open_low: bool) -> bool:
    low, high = bounds
    if low is not None and (value <= low if open_low else value < low):
        return False
    return high is None or value <= high


def describe_range(s: Setting) -> str:
    """"a positive integer", "a number in [0, 1]", "a number above 1", … of ``valid``."""
    what = "an integer" if s.kind == "integer" else "a number"
    low, high = s.valid
    if high is None:
        if low == 0 and s.open_low or (s.kind == "integer" and low == 1):
            return f"a positive {s.kind}"
        if low is None:
            return what
        return f"{what} above {low:g}" if s.open_low else f"{what} of at least {low:g}"
    return f"{what} in {'(' if s.open_low else '['}{low:g}, {high:g}]"


# ---------------------------------------------------------------------- documentation
def docstring(config_class: type, intro: str) -> str:
    """The numpydoc docstring of a config class: ``intro``, then every setting."""
    lines = [intro.strip(), "", "Parameters", "----------"]
    for name, s in specs(config_class).items():
        lines.append(f"{name} : {_type_text(s)}")
        for paragraph in s.doc.strip().split("\n\n"):
            lines += ["    " + line for line in _wrap(paragraph)] + [""]
        if s.methods is not None:
            lines.insert(len(lines) - 1, f"    Read by {', '.join(s.methods)}.")
    return "\n".join(lines).rstrip() + "\n"


def _type_text(s: Setting) -> str:
    if s.kind == "choice":
        shown = "{" + ", ".join(repr(c) if isinstance(c, str) else str(c)
                                for c in s.choices) + "}"
        return f"{shown}, default={s.default!r}"
    base = s.type or {"integer": "int", "number": "float"}.get(s.kind, "mapping")
    if s.optional:
        return f"{base}, optional"
    return f"{base}, default={s.default!r}"


def _wrap(paragraph: str, width: int = 84) -> list[str]:
    words, lines, line = paragraph.split(), [], ""
    for word in words:
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    return lines + ([line] if line else [])


_ROLE = re.compile(r":(?:mod|func|class|meth|attr):`~?(?:[\w.]*\.)?(\w+)`")


def plain_text(doc: str) -> str:
    """A setting's description without reStructuredText's markup (for the API schema)."""
    text = _ROLE.sub(r"\1", doc)
    return " ".join(text.replace("``", "").split())
