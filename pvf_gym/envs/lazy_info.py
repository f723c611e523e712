"""``info`` as a dict whose values are computed when they are read.

An env step's ``info`` has two dozen keys, eight of them fresh arrays: built eagerly it
cost 5-9 µs per step (``scripts/bench_env.py``), more than the env's own Python, and most
steps nobody reads most keys (a training loop reads none; the benchmark reads a few). A
:class:`LazyInfo` holds a snapshot of the step's values (one array copy, taken at the step,
so a later step cannot change it) and a table of getters, one per key; a key's value is
computed from the snapshot the first time it is read and kept, so it is the same object on
every read and a change to it persists, as in a plain dict.

It **is** a ``dict`` (Gymnasium's checker asserts ``isinstance(info, dict)``), and every
Python-level use behaves as the plain dict of the same values: ``info[key]``, ``get``,
``in``, ``len``, iteration and ``keys``/``values``/``items`` (in the table's key order, then
keys the user added), ``dict(info)``, ``{**info}``, ``f(**info)``, ``==``, ``repr``,
``copy``/``deepcopy``/``pickle`` (which give a plain ``dict``), ``|``, and every mutation.
Anything that iterates, compares, copies or deletes first computes every value. Only C code
that reads a dict's storage directly, bypassing its methods (``dict.copy(info)`` called
unbound, say), would see the keys computed so far; one key is always computed at
construction, so even such code never mistakes an info for an empty dict (the json
encoder's fast path for ``{}`` checks exactly that).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any, NamedTuple

_MISSING = object()


class LazyInfo(dict):  # type: ignore[type-arg]
    """A dict of ``getters``' keys whose values are ``getters[key](snapshot)`` on first read.

    ``getters`` (keys in the order the info lists them) and ``whole`` (``snapshot`` → the
    dict of every key, in that order: what a read of the whole info computes, faster than
    key by key) are shared by every info of an env; ``snapshot`` is this step's values,
    owned by this info alone. The first key is computed at once (module docstring).
    """

    __slots__ = ("_getters", "_whole", "_snapshot", "_full")

    def __init__(
        self,
        getters: Mapping[str, Callable[[Any], Any]],
        whole: Callable[[Any], dict[str, Any]],
        snapshot: Any,
    ) -> None:
        self._getters = getters
        self._whole = whole
        self._snapshot = snapshot
        self._full = False
        first = next(iter(getters))
        dict.__setitem__(self, first, getters[first](snapshot))

    # ------------------------------------------------------------------ one key
    def __getitem__(self, key: str) -> Any:
        value = dict.get(self, key, _MISSING)
        if value is not _MISSING:
            return value
        if not self._full:
            getter = self._getters.get(key)
            if getter is not None:
                value = getter(self._snapshot)
                dict.__setitem__(self, key, value)
                return value
        raise KeyError(key)

    def get(self, key: str, default: Any = None) -> Any:  # type: ignore[override]
        """``info[key]`` if the key is there, else ``default``."""
        value = dict.get(self, key, _MISSING)
        if value is not _MISSING:
            return value
        if not self._full and key in self._getters:
            return self[key]
        return default

    def __contains__(self, key: object) -> bool:
        return dict.__contains__(self, key) or (not self._full and key in self._getters)

    def setdefault(self, key: str, default: Any = None) -> Any:
        """``info[key]``, after setting it to ``default`` if it is not there."""
        if key in self:
            return self[key]
        dict.__setitem__(self, key, default)
        return default

    # ------------------------------------------------------------------ every key
    def materialize(self) -> None:
        """Compute every value, in the getters' key order followed by the keys added.

        Values already read (or set by the user) are kept as they are, in their place.
        """
        if self._full:
            return
        values = self._whole(self._snapshot)
        for key, value in dict.items(self):
            values[key] = value
        dict.clear(self)
        dict.update(self, values)
        self._full = True
        self._snapshot = None

    def __iter__(self) -> Iterator[str]:
        self.materialize()
        return dict.__iter__(self)

    def __reversed__(self) -> Iterator[str]:
        self.materialize()
        return dict.__reversed__(self)  # type: ignore[no-any-return]

    def __len__(self) -> int:
        self.materialize()
        return dict.__len__(self)

    def keys(self) -> Any:
        """The keys (a ``dict_keys`` view), every value computed first."""
        self.materialize()
        return dict.keys(self)

    def values(self) -> Any:
        """The values (a ``dict_values`` view), every value computed first."""
        self.materialize()
        return dict.values(self)

    def items(self) -> Any:
        """The items (a ``dict_items`` view), every value computed first."""
        self.materialize()
        return dict.items(self)

    def __repr__(self) -> str:
        self.materialize()
        return dict.__repr__(self)

    def __eq__(self, other: object) -> bool:
        self.materialize()
        if isinstance(other, LazyInfo):
            other.materialize()
        return dict.__eq__(self, other)

    def __ne__(self, other: object) -> bool:
        equal = self.__eq__(other)
        return equal if equal is NotImplemented else not equal

    __hash__ = None  # type: ignore[assignment]

    def __or__(self, other: Any) -> Any:
        self.materialize()
        return dict(self) | other

    def __ror__(self, other: Any) -> Any:
        self.materialize()
        return other | dict(self)

    def __ior__(self, other: Any) -> LazyInfo:
        self.update(other)
        return self

    def copy(self) -> dict[str, Any]:
        """A plain dict of every key and value (a shallow copy, as ``dict.copy``)."""
        self.materialize()
        return dict(dict.items(self))

    def __reduce__(self) -> tuple[type, tuple[dict[str, Any]]]:
        # pickle, copy and deepcopy give the plain dict of the same keys and values.
        return (dict, (self.copy(),))

    # ------------------------------------------------------------------ mutations
    def __delitem__(self, key: str) -> None:
        self.materialize()
        dict.__delitem__(self, key)

    def pop(self, key: str, *default: Any) -> Any:
        """Remove ``key`` and return its value (or ``default``), as ``dict.pop``."""
        self.materialize()
        return dict.pop(self, key, *default)

    def popitem(self) -> tuple[str, Any]:
        """Remove and return the last item, as ``dict.popitem``."""
        self.materialize()
        return dict.popitem(self)

    def clear(self) -> None:
        """Remove every key."""
        self.materialize()
        dict.clear(self)


class InfoBuilders(NamedTuple):
    """How an info is computed from its snapshot: one getter per key, and every key at once
    (what :class:`LazyInfo` takes after its snapshot)."""

    getters: dict[str, Callable[[Any], Any]]
    whole: Callable[[Any], dict[str, Any]]


def compile_builders(
    plan: Sequence[tuple[str, str]],
    key_prelude: str,
    whole_prelude: str,
    names: Mapping[str, Any],
) -> InfoBuilders:
    """The getters and the whole-info builder of ``plan``, compiled from its expressions.

    ``plan`` lists (key, Python expression of the key's value); ``key_prelude`` and
    ``whole_prelude`` are the statements that bind the expressions' names from ``snap``,
    for one key and for every key (where e.g. one ``tolist()`` serves all scalars). The
    whole info is one dict display, as a hand-written builder would be, so reading an info
    whole costs what building it eagerly did; the plan stays the one statement of the
    layout. ``names`` are the globals the expressions use (``np``, say).
    """
    scope: dict[str, Any] = dict(names)
    body = "".join(f"\n        {key!r}: {expr}," for key, expr in plan)
    source = f"def whole(snap):\n    {whole_prelude}\n    return {{{body}\n    }}\n"
    for j, (_, expr) in enumerate(plan):
        source += f"def get_{j}(snap):\n    {key_prelude}\n    return {expr}\n"
    exec(compile(source, "<pvf_gym info builders>", "exec"), scope)  # noqa: S102
    getters = {key: scope[f"get_{j}"] for j, (key, _) in enumerate(plan)}
    return InfoBuilders(getters, scope["whole"])
