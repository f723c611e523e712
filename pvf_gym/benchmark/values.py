"""Values typed on the command line: ``KEY=VALUE`` parsed as a user means it.

One owner for the grammar of ``--env-kwarg KEY=VALUE``, the ``?KEY=VALUE&...`` of an
``--operators`` factory and of a ``--methods`` entry, and ``pvf sweep --param`` values, so
the benchmark's design (which reads a method's parameters back from its label) and the CLI
parse them alike.
"""

from __future__ import annotations

import math
from typing import Any


class EnvKwargError(ValueError):
    """A bad ``--env-kwarg``: reported on one line with exit status 2, like a usage error."""


def parse_value(text: str) -> Any:
    """A ``--env-kwarg`` value as a user means it: bool, None, int, float, else the string.

    ``true``/``false`` (any case) are booleans and ``none``/``null`` None, as a shell user
    writes them; a value in matching single or double quotes stays a string, so
    ``guides='7'`` can name a file called 7. Non-finite floats are refused: design.json
    holds strict JSON, and no env option means NaN.
    """
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered in ("none", "null"):
        return None
    try:
        return int(text)
    except ValueError:
        pass
    try:
        number = float(text)
    except ValueError:
        return text
    if not math.isfinite(number):
        raise EnvKwargError(f"--env-kwarg value {text!r} is not a finite number")
    return number


def parse_query(query: str, where: str, what: str) -> dict[str, Any]:
    """``KEY=VALUE&KEY=VALUE`` as a dict of parsed values (:func:`parse_value`).

    ``where`` starts every error (e.g. ``--operators 'x:f?a'``) and ``what`` names a key's
    kind (``factory kwarg``, ``method parameter``). An empty query is an empty dict; a
    token without ``=``, an empty key, a key given twice or a bad value is a ValueError.
    """
    out: dict[str, Any] = {}
    for token in (t for t in query.split("&") if t) if query else ():
        key, eq, raw = token.partition("=")
        if not eq or not key.strip():
            raise ValueError(f"{where}: {what} {token!r} must be KEY=VALUE")
        if key.strip() in out:
            raise ValueError(f"{where}: {what} {key.strip()!r} given twice")
        try:
            out[key.strip()] = parse_value(raw)
        except EnvKwargError as exc:
            raise ValueError(f"{where}: {exc}") from exc
    if query and not out:
        raise ValueError(f"{where}: nothing after '?'; write ?KEY=VALUE&KEY=VALUE")
    return out
