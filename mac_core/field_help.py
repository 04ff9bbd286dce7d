"""Documentation read from the code itself, so help texts in the UI and the CLI never drift from it."""

from __future__ import annotations

import ast
import inspect
import textwrap


def field_docs(cls) -> dict[str, str]:
    """{field name: docstring} for the string literals written under a dataclass's fields.

    The convention (one docstring under each field) is

        slip: float = 0.0
        \"\"\"Probability in [0, 1] that ...\"\"\"

    Python keeps no such attribute docstrings at runtime, so they are read from the class source.
    Fields without a docstring are left out; a class whose source is unavailable gives {}.
    """
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    tree = ast.parse(source)
    node = next((n for n in tree.body if isinstance(n, ast.ClassDef)), None)
    if node is None:
        return {}
    docs: dict[str, str] = {}
    body = node.body
    for stmt, nxt in zip(body, body[1:], strict=False):
        if not (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)):
            continue
        if isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str):
            docs[stmt.target.id] = inspect.cleandoc(nxt.value.value)
    return docs
