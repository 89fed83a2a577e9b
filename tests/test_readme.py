"""README.md's Python tour runs, and prints what it says.

Every ```` ```python ```` block of README.md is executed in order, in one namespace. A
statement whose trailing comment (on its last line) starts with a literal is a *claim*, checked
against the statement's value (an expression's value, or the name an assignment binds):

- the comment is a comma-separated list; each item begins with a literal (a number,
  ``True``/``False``/``None``, a quoted string, or a tuple/list of those) and may go on with a
  unit or prose (``1.937557 s``, ``-23.84 (truth -24)``); the first item that does not begin
  with a literal ends the claim (``True, 1.94, what was verified`` claims two values);
- a value that is a tuple is matched item by item (``a, b   # 1.5 s, True``);
- a number is compared at the precision it is printed: ``1.937557`` claims
  ``|value - 1.937557| <= 5e-7``, ``9.40`` ``<= 5e-3``, ``2e-4`` ``<= 5e-5``, ``-1302``
  ``<= 0.5``; booleans, ``None`` and strings exactly;
- ``# == EXPR`` claims the value equals ``EXPR`` (evaluated in the same namespace) to a relative
  1e-12.

Any other comment (``# exact state at any times``) is prose and not checked. A claim that
begins like a literal but does not parse is an error, never silently prose.
"""

from __future__ import annotations

import ast
import io
import math
import os
import re
import tokenize
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

README = Path(__file__).resolve().parent.parent / "README.md"

_NUMBER = re.compile(r"[-+]?(?:\d+(?:\.(\d*))?|\.(\d+))(?:[eE]([-+]?\d+))?(?![\w.])")
_WORD = re.compile(r"(True|False|None)(?!\w)")


class ClaimSyntaxError(ValueError):
    """A comment that begins like a claim but is not one."""


@dataclass(frozen=True)
class Num:
    value: float
    tol: float
    text: str


@dataclass(frozen=True)
class Lit:
    value: Any


@dataclass(frozen=True)
class Seq:
    items: tuple


def _literal(s: str, i: int) -> tuple[Any, int] | None:
    """The literal at ``s[i:]`` and the position after it, or None."""
    m = _NUMBER.match(s, i)
    if m:
        decimals = len(m.group(1) or m.group(2) or "")
        exp = int(m.group(3) or 0)
        return Num(float(m.group(0)), 0.5 * 10.0 ** (exp - decimals), m.group(0)), m.end()
    m = _WORD.match(s, i)
    if m:
        return Lit(ast.literal_eval(m.group(1))), m.end()
    if i < len(s) and s[i] in "'\"":
        j = s.find(s[i], i + 1)
        if j < 0:
            raise ClaimSyntaxError(f"unterminated string in {s!r}")
        return Lit(ast.literal_eval(s[i:j + 1])), j + 1
    if i < len(s) and s[i] in "([":
        close = ")" if s[i] == "(" else "]"
        items = []
        j = i + 1
        while True:
            while j < len(s) and s[j] == " ":
                j += 1
            if j < len(s) and s[j] == close:
                return Seq(tuple(items)), j + 1
            got = _literal(s, j)
            if got is None:
                raise ClaimSyntaxError(f"not a literal at {s[j:]!r} in {s!r}")
            items.append(got[0])
            j = got[1]
            while j < len(s) and s[j] == " ":
                j += 1
            if j < len(s) and s[j] == ",":
                j += 1
            elif not (j < len(s) and s[j] == close):
                raise ClaimSyntaxError(f"expected ',' or {close!r} at {s[j:]!r} in {s!r}")
    return None


def parse_claim(comment: str) -> list | str | None:
    """The items a comment claims (a list), the expression of an ``==`` claim (a str), or
    None for prose."""
    s = comment.strip()
    if s.startswith("=="):
        return s[2:].strip()
    items: list = []
    i = 0
    while True:
        while i < len(s) and s[i] == " ":
            i += 1
        got = _literal(s, i)
        if got is None:
            return items or None
        items.append(got[0])
        i = got[1]
        depth = 0  # skip the unit and prose up to the next top-level comma
        while i < len(s) and not (s[i] == "," and depth == 0):
            depth += s[i] in "([{"
            depth -= s[i] in ")]}"
            i += 1
        if i >= len(s):
            return items
        i += 1


def _compare(value: Any, item: Any, where: str) -> None:
    if isinstance(item, Num):
        assert isinstance(value, int | float | np.integer | np.floating) and not isinstance(
            value, bool | np.bool_), f"{where}: {value!r} is not a number (claimed {item.text})"
        assert abs(float(value) - item.value) <= item.tol * (1 + 1e-9), (
            f"{where}: {float(value)!r} is not {item.text} (to {item.tol:g})")
    elif isinstance(item, Seq):
        assert isinstance(value, tuple | list | np.ndarray), f"{where}: {value!r} not a sequence"
        assert len(value) == len(item.items), f"{where}: {value!r} has not {len(item.items)} items"
        for k, (v, it) in enumerate(zip(value, item.items, strict=True)):
            _compare(v, it, f"{where}[{k}]")
    elif isinstance(item.value, bool) or item.value is None:
        ok = (value is item.value or (isinstance(value, np.bool_) and bool(value) is item.value))
        assert ok, f"{where}: {value!r} is not {item.value!r}"
    else:
        assert value == item.value, f"{where}: {value!r} != {item.value!r}"


def check(value: Any, claim: list | str, namespace: dict | None = None,
          where: str = "value") -> None:
    """Assert that ``value`` is what ``claim`` (from :func:`parse_claim`) says."""
    if isinstance(claim, str):
        other = eval(claim, namespace if namespace is not None else {})  # noqa: S307
        if isinstance(value, float | np.floating):
            assert math.isclose(value, other, rel_tol=1e-12, abs_tol=0.0), (
                f"{where}: {value!r} != {claim} = {other!r}")
        else:
            assert value == other, f"{where}: {value!r} != {claim} = {other!r}"
        return
    if len(claim) == 1 and not (isinstance(value, tuple) and not isinstance(claim[0], Seq)):
        _compare(value, claim[0], where)
        return
    assert isinstance(value, tuple) and len(value) >= len(claim), (
        f"{where}: {value!r} does not have the {len(claim)} claimed items")
    for k, item in enumerate(claim):
        _compare(value[k], item, f"{where}[{k}]")


# --------------------------------------------------------------------------- the README
@dataclass(frozen=True)
class Statement:
    line: int  # in README.md
    source: str
    node: ast.stmt
    claim: list | str | None
    comment: str


def readme_statements() -> list[Statement]:
    """Every top-level statement of README's python blocks, in order, with its claim."""
    text = README.read_text()
    out = []
    for m in re.finditer(r"^```python\n(.*?)^```", text, re.S | re.M):
        first = text.count("\n", 0, m.start(1)) + 1  # README line of the block's first line
        code = m.group(1)
        comments = {tok.start[0]: tok.string[1:] for tok in
                    tokenize.generate_tokens(io.StringIO(code).readline)
                    if tok.type == tokenize.COMMENT}
        for node in ast.parse(code).body:
            comment = comments.get(node.end_lineno, "")
            claim = parse_claim(comment) if comment else None
            if claim is not None and not isinstance(node, ast.Expr) and not (
                    isinstance(node, ast.Assign) and len(node.targets) == 1
                    and isinstance(node.targets[0], ast.Name)):
                raise ClaimSyntaxError(f"README.md:{first + node.lineno - 1}: a claim on a "
                                       "statement that is neither an expression nor `name = `")
            out.append(Statement(first + node.lineno - 1, ast.get_source_segment(code, node),
                                 node, claim, comment.strip()))
    return out


STATEMENTS = readme_statements()
CLAIMS = [s for s in STATEMENTS if s.claim is not None]


@pytest.fixture(scope="module")
def readme_run() -> dict[int, Any]:
    """Run the tour once; the value of every claimed statement by its README line."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    ns: dict[str, Any] = {"__name__": "readme"}
    values: dict[int, Any] = {}
    for st in STATEMENTS:
        if isinstance(st.node, ast.Expr):
            values[st.line] = eval(compile(ast.Expression(st.node.value), "README.md", "eval"),
                                   ns)  # noqa: S307
        else:
            exec(compile(ast.Module([st.node], []), "README.md", "exec"), ns)  # noqa: S102
            if st.claim is not None:
                values[st.line] = ns[st.node.targets[0].id]
    values["namespace"] = ns
    return values


def test_the_readme_makes_claims():
    assert len(CLAIMS) >= 10, [c.source for c in CLAIMS]


@pytest.mark.parametrize("st", CLAIMS, ids=[f"line{c.line}" for c in CLAIMS])
def test_readme_prints_what_it_says(readme_run, st):
    check(readme_run[st.line], st.claim, readme_run["namespace"],
          where=f"README.md:{st.line}: {st.source}  # {st.comment}")


# --------------------------------------------------------------------------- the convention
@pytest.mark.parametrize("comment, value", [
    ("1.937557 s, (1.549669,), 1.230351 rad/s", (1.9375569713, (1.5496689745,), 1.2303508058)),
    ("True, 1.9375569714, what was verified and how", (True, 1.93755697137, "Ipopt: ...")),
    ("-1302 < 0: unstable in straight running", -1302.103),
    ("8.1311 s, ('bang-', 'bang+', 'bang-')", (8.13106616, ("bang-", "bang+", "bang-"))),
    ("True, -23.84 (truth -24), 0.22", (np.True_, -23.8408, 0.2206)),
    ("7.26 s (0.89 T*), 2e-4 rad", (7.258, 2.185e-4)),
    ("9.40 s: 16 % longer", 9.4031),
    ("None", None),
    ("[1, 2.5]", [1, 2.5]),
])
def test_claims_pass_on_the_printed_values(comment, value):
    check(value, parse_claim(comment))


@pytest.mark.parametrize("comment, value", [
    ("1.937557 s", 1.9375580),  # one unit beyond the last printed digit
    ("1.937557 s, (1.549669,)", (1.937557, (1.549679,))),
    ("9.40 s", 9.406),
    ("2e-4 rad", 2.6e-4),
    ("-1302", -1302.6),
    ("True, 1.5", (False, 1.5)),
    ("True", 1),  # not a boolean
    ("1.5", True),  # not a number
    ("8.1 s, ('bang-', 'bang+')", (8.1, ("bang+", "bang-"))),
    ("(1, 2)", (1, 2, 3)),
    ("1.0, 2.0, 3.0", (1.0, 2.0)),  # fewer values than claimed
])
def test_claims_fail_on_other_values(comment, value):
    with pytest.raises(AssertionError):
        check(value, parse_claim(comment))


def test_prose_is_not_a_claim_and_bad_claims_are_errors():
    for prose in ("exact state at any times (vectorised)", "Section 5 vehicle (alpha = 13.16)",
                  "s.psi, s.r, s.rdot, s.u on 500 times", "the paper's eq. 10-33, corrected"):
        assert parse_claim(prose) is None
    assert parse_claim("== plan(m, 0, 6).duration") == "plan(m, 0, 6).duration"
    check(0.1 + 0.2, "0.3")
    with pytest.raises(AssertionError):
        check(0.3001, "0.3")
    for bad in ("(1, two)", "[1, 2", "'open"):
        with pytest.raises(ClaimSyntaxError):
            parse_claim(bad)
