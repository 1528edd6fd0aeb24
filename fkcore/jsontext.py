"""Parsing JSON that may be hostile: every way ``json.loads`` or a later step
can break on a document is one InputError naming the place.

``json.loads`` alone lets through, or fails with something other than a
JSONDecodeError on: NaN and Infinity literals, numbers like ``1e400`` (they
parse as infinity), integers too large for a float (``float()`` then raises
OverflowError) or longer than Python's 4,300-digit limit (ValueError), deep
nesting (RecursionError, here or later in any recursive step), and lone
surrogates such as ``"\\ud800"`` (they are not Unicode, and fail as soon as a
name is written out). ``loads`` refuses all of them; ``check_values`` is the
walk behind it, for documents parsed elsewhere.
"""

from __future__ import annotations

import json
import math
import re
import sys

from .errors import InputError

# Deeper nesting than any fk format uses; a bound keeps every later step
# (schema messages, repr, writers) far from Python's recursion limit.
MAX_DEPTH = 64
# The largest integer a float64 holds without overflowing.
_LARGEST_FLOAT_INT = int(sys.float_info.max)
_LONG_DIGITS = re.compile(r"\d{4000,}")
_SURROGATE_ESCAPE = re.compile(r"\\u[dD][89a-fA-F]")
_LONG_INTEGER = re.compile(r"\d{300,}")


def lines(text: str) -> list[str]:
    """The lines of a JSON Lines text, split at LF, CRLF or CR only:
    str.splitlines also splits at U+2028, U+2029 and U+0085, which a JSON
    string may hold as they are (orjson writes them so: a joint named
    "a\u2028b" broke its row in two)."""
    return _LINE_BREAK.split(text)


_LINE_BREAK = re.compile(r"\r\n?|\n")


def loads(text: str, source: str | None, *, place=None, finite: bool = True, object_pairs_hook=None):
    """The document in ``text``, or an InputError naming ``source`` and, where
    the parser says, the line and column; the parsed document then passes
    ``check_values`` (``place`` formats its paths, ``finite`` refuses
    non-finite numbers)."""
    doc = parse(text, source, object_pairs_hook=object_pairs_hook)
    check_values(doc, source, place=place, finite=finite)
    return doc


def parse(text: str, source: str | None, *, object_pairs_hook=None):
    """``json.loads`` with its failures as InputErrors, and no check of the values."""
    try:
        return json.loads(text, parse_constant=_reject_constant, object_pairs_hook=object_pairs_hook)
    except InputError as err:            # a NaN or Infinity literal, a duplicate key
        raise err.with_source(source) if source is not None else err
    except json.JSONDecodeError as err:
        raise InputError(f"invalid JSON: {err.msg} (line {err.lineno}, column {err.colno})", source) from None
    except RecursionError:
        raise InputError(f"invalid JSON: nested more deeply than fk reads (at most {MAX_DEPTH} levels)",
                         source) from None
    except ValueError:                   # an integer past Python's digit limit
        match = _LONG_DIGITS.search(text)
        where = f" (line {_line_of(text, match.start())})" if match else ""
        raise InputError(f"invalid JSON: an integer has thousands of digits{where}", source) from None


def no_duplicate_keys(pairs):
    """A JSON object from its (key, value) pairs, as ``object_pairs_hook``:
    a key given twice in one object is an InputError naming it (``json``
    alone keeps the last, so ``{"link0": 1, "link0": 2}`` would pose at 2)."""
    obj = {}
    for key, value in pairs:
        if key in obj:
            raise InputError(f"key {shown(key)} appears twice in one object")
        obj[key] = value
    return obj


def check_values(doc, source: str | None, *, place=None, finite: bool = True) -> None:
    """Refuse, naming the place (``place(path)`` formats a path of keys and
    indices; default ``joints[3].name``): nesting deeper than MAX_DEPTH,
    strings and keys that are not valid Unicode, integers too large for a
    float, and (when ``finite``) non-finite numbers."""
    place = place or path_text
    pending = [(doc, ())]
    while pending:
        value, path = pending.pop()
        if isinstance(value, dict):
            if len(path) >= MAX_DEPTH:
                raise InputError(f"{place(path)}: nested more deeply than fk reads (at most {MAX_DEPTH} levels)",
                                 source)
            for key, item in value.items():
                if not is_unicode(key):
                    raise InputError(f"{place(path)}: key {key!r} is not valid Unicode (a lone surrogate)", source)
                pending.append((item, path + (key,)))
        elif isinstance(value, list):
            if len(path) >= MAX_DEPTH:
                raise InputError(f"{place(path)}: nested more deeply than fk reads (at most {MAX_DEPTH} levels)",
                                 source)
            pending.extend((item, path + (i,)) for i, item in enumerate(value))
        elif isinstance(value, str):
            if not is_unicode(value):
                raise InputError(f"{place(path)}: {shown(value)} is not valid Unicode (a lone surrogate)", source)
        elif isinstance(value, bool):
            continue
        elif isinstance(value, int):
            if abs(value) > _LARGEST_FLOAT_INT:
                raise InputError(f"{place(path)}: the integer {shown(value)} is too large for a number", source)
        elif isinstance(value, float) and finite and not math.isfinite(value):
            raise InputError(f"{place(path)}: {value} is not a finite number (it overflows a double)", source)


def may_need_checking(text: str) -> bool:
    """Whether ``text`` could hold a lone surrogate or an integer too large
    for a float: a cheap scan, so large documents whose numbers are checked
    later skip the walk."""
    return bool(_SURROGATE_ESCAPE.search(text) or _LONG_INTEGER.search(text))


def path_text(path) -> str:
    """``accessors[3].count`` for the path ("accessors", 3, "count")."""
    out = ""
    for key in path:
        out += f"[{key}]" if isinstance(key, int) else (f".{key}" if out else str(key))
    return out or "the document"


def shown(value, width: int = 40) -> str:
    """``repr(value)``, cut to ``width`` characters (a hostile value may be huge)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10 ** 30:
        digits = len(str(abs(value))) if abs(value) < 10 ** 4000 else 4000
        return f"{'-' if value < 0 else ''}{str(abs(value))[:12]}... ({digits:,} digits)"
    if isinstance(value, (list, dict)) and len(value) > 8:
        return f"a {'list' if isinstance(value, list) else 'object'} of {len(value):,} items"
    text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


def is_unicode(text: str) -> bool:
    if text.isascii():                  # constant time: a megabyte of base64 is not copied
        return True
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _line_of(text: str, position: int) -> int:
    return text.count("\n", 0, position) + 1


def _reject_constant(name: str):
    raise InputError(f"{name} is not a number (JSON has no {name})")
