"""Reading YAML input with bounds, so that a hostile file is refused at once.

PyYAML's safe loader builds only plain data, yet a small file can still cost minutes or crash:

* anchors and aliases (``&a`` and ``*a``) repeat what they name, so a "billion laughs" file of a
  few hundred bytes stands for a billion nodes. Composing it is quick (an alias shares the node
  it names), but anything that walks or prints the value (a validation message) never ends;
* nesting (``[[[[...]]]]``) makes the composer recurse once per level (a few hundred levels
  raise ``RecursionError``), and the scanner slow down with each level;
* Python refuses to convert an integer of more than 4300 digits (``ValueError``).

:class:`BoundedLoader` counts the nodes as they are composed, every alias expanded (an alias
counts the nodes of what it names, known once that is composed), bounds the nesting depth and
the length of integers, and raises :class:`InputLimitError` with the position as soon as a bound
is passed, so that refusing costs at most the composing of ``max_nodes`` nodes (PyYAML composes
some 20,000 a second); :func:`read_bounded_text` reads at most a given number of bytes of a file.
The bounds are class attributes, set by the formats that use the loader (:mod:`hierplan.scenario`).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode


class InputLimitError(ValueError):
    """An input passes one of the bounds of this module.

    Attributes:
        message: what is wrong, e.g. ``"nested deeper than 32 levels"``.
        mark: PyYAML's position of the offending node (``None`` for a whole file).
    """

    def __init__(self, message: str, mark: yaml.Mark | None = None) -> None:
        self.message = message
        self.mark = mark
        super().__init__(f"{self.where}: {message}" if self.where else message)

    @property
    def where(self) -> str:
        """``"line L, column C"`` (1-based) of the offending node, or ``""``."""
        if self.mark is None:
            return ""
        return f"line {self.mark.line + 1}, column {self.mark.column + 1}"


class BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe loader with bounds on the expanded node count, nesting and integers; it
    also reads ``1e-3`` and ``2E5`` as floats, as YAML 1.2 does (PyYAML follows YAML 1.1, where
    a float needs a dot and a signed exponent, so ``1e-3`` would be the string ``"1e-3"``).

    >>> class Small(BoundedLoader):
    ...     max_nodes = 100
    >>> yaml.load("a: &x [1, 2, 3]\\nb: [*x, *x]", Loader=Small)
    {'a': [1, 2, 3], 'b': [[1, 2, 3], [1, 2, 3]]}
    >>> yaml.load("a: &x [1, 2, 3]\\nb: [" + ", ".join(["*x"] * 30) + "]", Loader=Small)
    Traceback (most recent call last):
    ...
    hierplan.bounded_yaml.InputLimitError: line 2, column 97: with its aliases expanded the \
document has more than 100 nodes
    """

    max_nodes: int = 20_000
    """Most nodes (scalars, sequences and mappings, aliases expanded) a document may have."""
    max_depth: int = 32
    """Deepest nesting of sequences and mappings."""
    max_int_digits: int = 4000
    """Longest integer, in characters (Python converts at most 4300 digits)."""

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._depth = 0
        self._sizes: dict[int, int] = {}  # id(node) -> expanded node count, once composed
        self._count = 0  # nodes composed so far, each alias counting what it names

    def compose_node(self, parent: Node | None, index: Any) -> Node:
        alias = self.check_event(AliasEvent)
        mark = self.peek_event().start_mark
        if self._depth >= self.max_depth:
            raise InputLimitError(f"nested deeper than {self.max_depth} levels", mark)
        self._depth += 1
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if alias:
            if id(node) not in self._sizes:  # named by an alias inside itself
                raise InputLimitError("an alias refers to a node that contains it", mark)
            self._count += self._sizes[id(node)]
        else:
            self._sizes[id(node)] = 1 + sum(self._sizes[id(c)] for c in _children(node))
            self._count += 1
        if self._count > self.max_nodes:
            raise InputLimitError(
                f"with its aliases expanded the document has more than {self.max_nodes} nodes",
                mark,
            )
        return node

    def fetch_flow_collection_start(self, TokenClass: type) -> None:  # noqa: N803 - PyYAML's
        # Bounded already in the scanner: it looks ahead up to 1024 characters for a possible
        # key, at a cost growing with the nesting, before the composer sees the first level.
        if self.flow_level >= self.max_depth:
            raise InputLimitError(f"nested deeper than {self.max_depth} levels", self.get_mark())
        super().fetch_flow_collection_start(TokenClass)

    def construct_yaml_int(self, node: ScalarNode) -> int:
        if len(node.value) > self.max_int_digits:
            raise InputLimitError(
                f"an integer of {len(node.value)} characters, more than {self.max_int_digits}",
                node.start_mark,
            )
        return super().construct_yaml_int(node)


BoundedLoader.add_constructor("tag:yaml.org,2002:int", BoundedLoader.construct_yaml_int)
BoundedLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def _children(node: Node) -> list[Node]:
    if isinstance(node, SequenceNode):
        return node.value
    if isinstance(node, MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def read_bounded_text(path: str | Path, max_bytes: int) -> str:
    """The UTF-8 text of the file ``path``, refused if it is larger than ``max_bytes``.

    At most ``max_bytes + 1`` bytes are read, so even an endless file (``/dev/zero``) returns
    at once.

    Raises:
        InputLimitError: for a file larger than ``max_bytes``.
        OSError: when the file cannot be opened or read.
        UnicodeDecodeError: when it is not UTF-8.
    """
    with Path(path).open("rb") as f:
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise InputLimitError(f"the file is larger than {max_bytes} bytes")
    return data.decode("utf-8")
