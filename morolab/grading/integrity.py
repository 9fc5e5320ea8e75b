"""Integrity flags for the instructor to look at (never a grade by themselves): answers that use a
morolab function the exercise asks students to write themselves, and answers identical across
the class once names, comments and docstrings are set aside."""

from __future__ import annotations

import ast
import hashlib

from .runner import strip_magics

__all__ = ["forbidden_uses", "answer_hash", "parse_cells"]


def parse_cells(sources: list[str]) -> list[ast.Module | None]:
    """Each code cell parsed (None where it is not valid Python)."""
    trees = []
    for source in sources:
        try:
            trees.append(ast.parse(strip_magics(source)))
        except (SyntaxError, ValueError):
            trees.append(None)
    return trees


def _morolab_aliases(trees) -> set[str]:
    aliases = {"morolab"}
    for tree in trees:
        for node in ast.walk(tree) if tree is not None else ():
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] == "morolab":
                        aliases.add((a.asname or a.name).split(".")[0])
            elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "morolab":
                for a in node.names:
                    aliases.add(a.asname or a.name)
    return aliases


def _chain(node) -> list[str]:
    names = []
    while isinstance(node, ast.Attribute):
        names.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        names.append(node.id)
        return names[::-1]
    return []


def forbidden_uses(trees, forbidden) -> list[str]:
    """Where the notebook reaches a forbidden morolab name: ``ml.cubic_coefficients``,
    ``from morolab import cubic_coefficients``, ``getattr(ml, "cubic_coefficients")`` or a star
    import from morolab. Returns short descriptions (cell numbers count from 1, code cells only)."""
    forbidden = set(forbidden)
    if not forbidden:
        return []
    aliases = _morolab_aliases(trees)
    found = []
    for i, tree in enumerate(trees, start=1):
        if tree is None:
            continue
        for node in ast.walk(tree):
            hit = None
            if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "morolab":
                for a in node.names:
                    if a.name == "*":
                        hit = f"from {node.module} import *"
                    elif a.name in forbidden or set((node.module or "").split(".")) & forbidden:
                        hit = f"{node.module}.{a.name}"
            elif isinstance(node, ast.Attribute) and node.attr in forbidden:
                chain = _chain(node)
                if chain and chain[0] in aliases:
                    hit = ".".join(chain)
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "getattr" and len(node.args) >= 2:
                target, name = node.args[0], node.args[1]
                chain = _chain(target)
                if chain and chain[0] in aliases and not (isinstance(name, ast.Constant) and name.value not in forbidden):
                    hit = f"getattr({'.'.join(chain)}, {ast.unparse(name)})"
            if hit and f"{hit} (code cell {i})" not in found:
                found.append(f"{hit} (code cell {i})")
    return found


class _Renamer(ast.NodeTransformer):
    def __init__(self):
        self.names: dict[str, str] = {}

    def _name(self, name: str) -> str:
        return self.names.setdefault(name, f"_{len(self.names)}")

    def visit_arg(self, node):
        node.arg = self._name(node.arg)
        node.annotation = None
        return node

    def visit_Name(self, node):
        if isinstance(node.ctx, ast.Store) or node.id in self.names:
            node.id = self._name(node.id)
        return node


def answer_hash(trees, function: str) -> str | None:
    """A short hash of the (last) definition of ``function`` with its docstring, comments,
    annotations and local names set aside; None when the notebook does not define it."""
    found = None
    for tree in trees:
        for node in tree.body if tree is not None else ():
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name == function:
                found = node
    if found is None:
        return None
    node = ast.parse(ast.unparse(found)).body[0]  # a copy
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant) and isinstance(body[0].value.value, str):
        node.body = body[1:] or [ast.Pass()]
    node.returns = None
    node.decorator_list = []
    node = _Renamer().visit(node)
    return hashlib.sha256(ast.dump(node, include_attributes=False).encode()).hexdigest()[:12]
