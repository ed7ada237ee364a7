"""The claims' registry: one function per name (a second `def` of a name would silently
replace the first claim, and a lesson would print the other number)."""

import ast
import collections
import inspect

from tl_core import claims


def test_no_claim_is_defined_twice():
    tree = ast.parse(inspect.getsource(claims))
    names = collections.Counter(
        node.name for node in tree.body if isinstance(node, ast.FunctionDef)
    )
    assert [name for name, count in names.items() if count > 1] == []
