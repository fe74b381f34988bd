"""Reading an untrusted YAML file with bounded cost.

``yaml.safe_load`` builds no arbitrary objects, but it does follow aliases: a few lines of anchors
and aliases can stand for 10^9 values that every later pass over the document (validation, a
deep copy, an error message) would walk. So the file is bounded before it is parsed (a regular
file of at most ``MAX_FILE_BYTES``; ``/dev/zero`` never ends) and the composed node graph is
counted with every alias expanded before any Python object is built from it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from fcdapf_mav.fileformat.limits import MAX_FILE_BYTES, MAX_YAML_NODES
from fcdapf_mav.fileformat.problems import FormatError


def read_yaml(path: Path) -> Any:
    """The document of the YAML file ``path`` (``None`` for an empty file).

    Raises:
        FormatError: key path ``<file>`` (not a regular file, unreadable, too large, not UTF-8)
            or ``line N`` (not YAML, more than one document, too many values).
    """
    if not path.is_file():
        raise FormatError("<file>", str(path), "an existing regular file")
    try:
        with path.open("rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise FormatError("<file>", str(path), f"a readable file ({exc.strerror})") from None
    if len(data) > MAX_FILE_BYTES:
        raise FormatError(
            "<file>", str(path), f"a file of at most {MAX_FILE_BYTES} bytes (MAX_FILE_BYTES)"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FormatError("<file>", f"byte {exc.start}", "UTF-8 text") from None
    return parse_yaml(text)


def parse_yaml(text: str) -> Any:
    """The document of YAML ``text``, bounded as :func:`read_yaml`."""
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        count = _count(node, {}, set())
        if count > MAX_YAML_NODES:
            raise FormatError(
                _where(node),
                f"{count} values",
                f"at most {MAX_YAML_NODES} values with aliases expanded (MAX_YAML_NODES)",
            )
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        where = f"line {mark.line + 1}" if mark is not None else "<document>"
        raise FormatError(where, problem, "valid YAML (one document)") from None
    except RecursionError:
        raise FormatError(
            "<document>",
            "lists or mappings nested too deep",
            "a document nested at most a few hundred levels",
        ) from None
    finally:
        loader.dispose()


def _count(node: yaml.Node, memo: dict[int, int], open_nodes: set[int]) -> int:
    """Values under ``node`` with aliases expanded (shared nodes counted at every use)."""
    key = id(node)
    if key in memo:
        return memo[key]
    if key in open_nodes:
        raise FormatError(_where(node), "an alias of its own parent", "no recursive aliases")
    open_nodes.add(key)
    total = 1
    if isinstance(node, yaml.SequenceNode):
        for child in node.value:
            total += _count(child, memo, open_nodes)
            if total > MAX_YAML_NODES:
                break
    elif isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            total += _count(k, memo, open_nodes) + _count(v, memo, open_nodes)
            if total > MAX_YAML_NODES:
                break
    open_nodes.discard(key)
    memo[key] = total
    return total


def _where(node: yaml.Node) -> str:
    return f"line {node.start_mark.line + 1}" if node.start_mark is not None else "<document>"
