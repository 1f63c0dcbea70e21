"""
YAML read strictly: a key given twice in one mapping is an error, not a silent overwrite.

Plain YAML keeps the last of two equal keys, so a parameter written twice in a file would
take the second value without a word. The nodes' parameter schemas and the parameter files
the tools check are both read with :func:`load_strict`.
"""

from typing import Any

import yaml


class UniqueKeyLoader(yaml.SafeLoader):
    """A safe YAML loader that refuses a key given twice in one mapping."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        """
        Build a mapping; raise a ConstructorError naming a key that is given twice.

        :param node: the mapping node
        :param deep: build nested objects at once
        :return: the mapping
        """
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                hash(key)
            except TypeError:
                raise yaml.constructor.ConstructorError(
                    None, None, f'a key must be a plain value, not {key!r}',
                    key_node.start_mark) from None
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f'duplicate key {key!r}', key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


def load_strict(text: str) -> Any:
    """
    Parse YAML text as a safe loader does, refusing duplicate keys.

    :param text: the document
    :return: its value
    :raises yaml.YAMLError: if it is not YAML, or a mapping gives a key twice
    """
    return yaml.load(text, Loader=UniqueKeyLoader)  # noqa: S506 (a safe loader)
