"""The strict YAML reader of every input file (parameters, gains,
scenarios): Drake's yaml_load_typed does the typing; a pre-pass over the
raw node tree first rejects what it would silently accept.

Refused, with the file, line and column: a duplicate key in a mapping
(YAML would keep the last one), a number written as a quoted string
("51.6"), any explicit tag other than YAML's standard ones (in particular
!!python/object), and malformed YAML.

The node tree comes from PyYAML's composer, the parser under
pydrake.common.yaml (PyYAML is a declared dependency of the drake
package); nothing is constructed from it here.
"""

import math
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

_STANDARD_TAGS = {f"tag:yaml.org,2002:{name}" for name in (
    "str", "int", "float", "bool", "null", "map", "seq")}


class YamlInputError(ValueError):
    """A YAML input file that is malformed or ambiguous (a ValueError)."""


def _where(source, mark):
    """'file:line:column' of a PyYAML mark (1-based)."""
    if mark is None:
        return str(source)
    return f"{source}:{mark.line + 1}:{mark.column + 1}"


def _looks_like_number(text):
    try:
        value = float(text)
    except ValueError:
        return False
    return math.isfinite(value) or text.strip().lower() in (
        "nan", "inf", "-inf", "+inf", "infinity", "-infinity")


def _check_node(node, source):
    """Raises YamlInputError for a duplicate key, a quoted number or a
    non-standard tag anywhere under ``node``."""
    if node.tag not in _STANDARD_TAGS:
        raise YamlInputError(
            f"{_where(source, node.start_mark)}: the tag {node.tag!r} is "
            f"not allowed")
    if isinstance(node, yaml.ScalarNode):
        if node.style in ("'", '"') and _looks_like_number(node.value):
            raise YamlInputError(
                f"{_where(source, node.start_mark)}: {node.value!r} is a "
                f"quoted string; write a number without quotes")
    elif isinstance(node, yaml.SequenceNode):
        for item in node.value:
            _check_node(item, source)
    elif isinstance(node, yaml.MappingNode):
        seen = {}
        for key, value in node.value:
            _check_node(key, source)
            if key.value in seen:
                raise YamlInputError(
                    f"{_where(source, key.start_mark)}: duplicate key "
                    f"{key.value!r} (first at line {seen[key.value]})")
            seen[key.value] = key.start_mark.line + 1
            _check_node(value, source)


def read_yaml_text(filename=None, data=None):
    """(text, source name) of a file or a string."""
    if data is not None:
        return data, "<string>"
    try:
        return Path(filename).read_text(encoding="utf-8"), str(filename)
    except (OSError, UnicodeDecodeError) as e:
        raise YamlInputError(f"cannot read {filename}: {e}") from e


def check_yaml_text(text, source):
    """The raw node tree of ``text`` after the strict checks (None for an
    empty document); parse errors name the file, line and column."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        problem = e.problem or e.context or "malformed YAML"
        raise YamlInputError(f"{_where(source, mark)}: {problem}") from e
    except yaml.YAMLError as e:
        raise YamlInputError(f"{source}: malformed YAML: {e}") from e
    if root is not None:
        _check_node(root, source)
    return root


def mapping_keys(root, source):
    """The keys of a top-level mapping node (YamlInputError otherwise)."""
    if not isinstance(root, yaml.MappingNode) or not root.value:
        raise YamlInputError(f"{source}: expected a non-empty mapping")
    return [key.value for key, _ in root.value]


def strict_yaml_load(schema, *, filename=None, data=None, child_name=None,
                     what=None, source=None, **options):
    """yaml_load_typed(schema, ...) of a file or string after the strict
    checks; any failure is a ValueError "cannot read <what> from <file>:
    <file:line:column>: <problem>" (``source`` names a string's file)."""
    what = what or schema.__name__
    text, name = read_yaml_text(filename, data)
    source = source or name
    try:
        root = check_yaml_text(text, source)
        if root is None:
            raise YamlInputError(f"{source}: the document is empty")
        return yaml_load_typed(schema=schema, data=text,
                               child_name=child_name, **options)
    except Exception as e:
        raise ValueError(f"cannot read {what} from {source}: {e}") from e
