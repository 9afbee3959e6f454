"""The one strict reader of every YAML file the tool reads (parameters,
gains, scenarios, closed-loop configurations, maps), the size-limited
text reader under it (the primitive libraries' JSON too) and the strict
reader of JSON-lines files (the Monte Carlo results).

A file is read at most MAX_FILE_BYTES (more is refused), parsed by
PyYAML's composer (the parser under pydrake.common.yaml; nothing is
constructed by PyYAML) and typed here against the schema's type hints
(dataclasses, dict[str, ...], list[...], Optional, float, int, bool,
str); the dataclass is then built with its own checks.  Plain scalars
are read one way, YAML 1.2's core schema: ``1e1`` is the number 10,
``true``/``false`` the booleans, ``null``/``~``/empty nothing, all else a
string.

Refused, as one line "FILE:LINE:COLUMN: <what>: <problem>"
(YamlInputError, a ValueError): malformed YAML, several documents, any
explicit tag (``!!python/object``, ``!Custom``), aliases, a duplicate key,
a number written as a quoted string ("51.6"), a plain scalar that
YAML 1.1 reads as another value than YAML 1.2 (sexagesimal ``1:30``, hex
``0x33``, octal ``010``, ``1_000``, ``yes``/``no``/``on``/``off``), an
unknown key (a key the dataclass renamed, its RENAMED_KEYS {old: new},
named with its new name: renamed_key), a value of the wrong type, and
what the dataclass refuses.
"""

import dataclasses
import json
import math
import re
import types
import typing

import yaml

#: The largest file the tool reads (bytes).
MAX_FILE_BYTES = 1 << 20

_NULL = {"", "~", "null", "Null", "NULL"}
_BOOL = {"true": True, "True": True, "TRUE": True,
         "false": False, "False": False, "FALSE": False}
_INT = re.compile(r"[-+]?[0-9]+")
_FLOAT = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?")
_SPECIAL = re.compile(r"([-+]?)\.(inf|Inf|INF)|\.(nan|NaN|NAN)")
#: Plain scalars YAML 1.1 (PyYAML) and YAML 1.2 read differently.
_AMBIGUOUS = re.compile(
    r"[-+]?0[0-9_]+|[-+]?0[xXoObB][0-9a-fA-F_]*"          # 010, 0x33, 0o7
    r"|[-+]?[0-9][0-9_]*(:[0-5]?[0-9])+(\.[0-9_]*)?"      # 1:30
    r"|[-+]?[0-9][0-9.]*_[0-9_.]*([eE][-+]?[0-9]+)?"       # 1_000
    r"|yes|Yes|YES|no|No|NO|on|On|ON|off|Off|OFF")


class YamlInputError(ValueError):
    """An input file that is unreadable, malformed or ambiguous: one line
    "FILE:LINE:COLUMN: message" (a ValueError)."""

    def __init__(self, message):
        super().__init__(" ".join(str(message).splitlines()))


def _where(source, mark):
    """'file:line:column' of a PyYAML mark (1-based)."""
    if mark is None:
        return str(source)
    return f"{source}:{mark.line + 1}:{mark.column + 1}"


def read_text(filename, limit=MAX_FILE_BYTES):
    """The UTF-8 text of a file of at most ``limit`` bytes (at most limit
    + 1 are read); YamlInputError naming the file otherwise."""
    try:
        with open(filename, "rb") as f:
            raw = f.read(limit + 1)
    except OSError as e:
        raise YamlInputError(f"{filename}: {e.strerror or e}") from e
    if len(raw) > limit:
        raise YamlInputError(f"{filename}: larger than {limit} bytes; "
                             f"refused")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise YamlInputError(f"{filename}: not UTF-8 text (byte "
                             f"{e.start})") from e


class _Composer(yaml.SafeLoader):
    """PyYAML's composer, refusing explicit tags and aliases."""

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            raise YamlInputError(
                f"{_where(self.source, event.start_mark)}: the alias "
                f"*{event.anchor} is not allowed; write the value out")
        if getattr(event, "tag", None) is not None:
            raise YamlInputError(
                f"{_where(self.source, event.start_mark)}: the tag "
                f"{event.tag!r} is not allowed")
        return super().compose_node(parent, index)


def _compose(text, source):
    """The root node of one YAML document (None if empty)."""
    if len(text.encode("utf-8", "surrogatepass")) > MAX_FILE_BYTES:
        raise YamlInputError(f"{source}: larger than {MAX_FILE_BYTES} "
                             f"bytes; refused")
    loader = None
    try:
        loader = _Composer(text)
        loader.source = source
        return loader.get_single_node()
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        raise YamlInputError(f"{_where(source, mark)}: " + "; ".join(
            text for text in (e.context, e.problem) if text)) from e
    except yaml.reader.ReaderError as e:
        line = text.count("\n", 0, e.position) + 1
        column = e.position - (text.rfind("\n", 0, e.position) + 1) + 1
        raise YamlInputError(f"{source}:{line}:{column}: the character "
                             f"#x{e.character:04x} is not allowed") from e
    except yaml.YAMLError as e:
        raise YamlInputError(f"{source}: malformed YAML: {e}") from e
    except RecursionError as e:
        raise YamlInputError(f"{source}: nested too deeply") from e
    finally:
        if loader is not None:
            loader.dispose()


def _scalar(node, where):
    """The value of a scalar node, YAML 1.2 core schema."""
    text = node.value
    if node.style:  # quoted or block: a string
        try:
            float(text)
        except ValueError:
            return text
        raise YamlInputError(f"{where}: {text!r} is a quoted string; "
                             f"write a number without quotes")
    if _AMBIGUOUS.fullmatch(text):
        raise YamlInputError(
            f"{where}: {text!r} reads differently in YAML 1.1 and 1.2; "
            f"write a decimal number, true/false, or quote a string")
    if text in _NULL:
        return None
    if text in _BOOL:
        return _BOOL[text]
    if _INT.fullmatch(text) and len(text) <= 300:
        return int(text)
    if _FLOAT.fullmatch(text):
        return float(text)  # (an integer of over 300 digits overflows)
    special = _SPECIAL.fullmatch(text)
    if special:
        sign = -1.0 if special.group(1) == "-" else 1.0
        return math.nan if special.group(3) else sign * math.inf
    return text


def _kind(node):
    """A node for a message: "a mapping", "a list" or the scalar as
    written."""
    if not isinstance(node, yaml.ScalarNode):
        return "a mapping" if isinstance(node, yaml.MappingNode) else "a list"
    return repr(node.value) if node.style else node.value or "null"


def _typed(node, hint, source, label):
    """The value of ``node`` as the type hint ``hint`` (YamlInputError
    naming ``label`` and the node's line and column otherwise)."""
    where = _where(source, node.start_mark)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if isinstance(node, yaml.ScalarNode) and not node.style and \
                node.value in _NULL and type(None) in args:
            return None
        hint = next(a for a in args if a is not type(None))
        origin, args = typing.get_origin(hint), typing.get_args(hint)
    if dataclasses.is_dataclass(hint) or origin is dict or hint is dict:
        if not isinstance(node, yaml.MappingNode):
            raise YamlInputError(f"{where}: {label} must be a mapping, got "
                                 f"{_kind(node)}")
        return _mapping(node, hint, source, label)
    if origin in (list, tuple) or hint in (list, tuple):
        if not isinstance(node, yaml.SequenceNode):
            raise YamlInputError(f"{where}: {label} must be a list, got "
                                 f"{_kind(node)}")
        item = args[0] if args else typing.Any
        return [_typed(n, item, source, f"{label}[{i}]")
                for i, n in enumerate(node.value)]
    if not isinstance(node, yaml.ScalarNode):
        if hint is typing.Any:
            return _typed(node, list if isinstance(
                node, yaml.SequenceNode) else dict, source, label)
        raise YamlInputError(f"{where}: {label} must be a single value, "
                             f"got {_kind(node)}")
    value = _scalar(node, where)
    if hint is float and isinstance(value, (int, float)) and not \
            isinstance(value, bool):
        return float(value)
    if hint is typing.Any or type(value) is hint:
        return value
    expected = {float: "a number", int: "an integer", bool: "true or false",
                str: "a string"}.get(hint, getattr(hint, "__name__", hint))
    raise YamlInputError(f"{where}: {label} must be {expected}, got "
                         f"{_kind(node)}")


def renamed_key(schema, keys):
    """"'OLD' is now 'NEW'" for the first of ``keys`` that the dataclass
    ``schema`` renamed (its RENAMED_KEYS), "" if none."""
    table = getattr(schema, "RENAMED_KEYS", {})
    return next((f"{key!r} is now {table[key]!r}" for key in keys
                 if key in table), "")


def _keys(node, source, fields, label, schema=None):
    """The keys of a mapping node: names, no duplicate, each a field of
    ``fields`` (None: any name; a key ``schema`` renamed is refused
    naming the new one)."""
    keys, seen = [], {}
    for key_node, _ in node.value:
        where = _where(source, key_node.start_mark)
        key = _scalar(key_node, where) if isinstance(
            key_node, yaml.ScalarNode) else None
        if not isinstance(key, str):
            raise YamlInputError(f"{where}: a key must be a name, got "
                                 f"{_kind(key_node)}")
        if key in seen:
            raise YamlInputError(f"{where}: duplicate key {key!r} (first "
                                 f"at line {seen[key]})")
        seen[key] = key_node.start_mark.line + 1
        if fields is not None and renamed_key(schema, [key]):
            raise YamlInputError(f"{where}: in {label}, "
                                 f"{renamed_key(schema, [key])}")
        if fields is not None and key not in fields:
            raise YamlInputError(f"{where}: unknown key {key!r} in {label}; "
                                 f"expected some of {', '.join(fields)}")
        keys.append(key)
    return keys


def _mapping(node, hint, source, label):
    """A dict (string keys) or a dataclass of a mapping node."""
    fields = None
    if dataclasses.is_dataclass(hint):
        hints = typing.get_type_hints(hint)
        fields = {f.name: hints[f.name] for f in dataclasses.fields(hint)}
    keys = _keys(node, source, fields, label or hint.__name__, hint)
    item = (typing.get_args(hint) or (None, typing.Any))[1]
    values = {key: _typed(value, fields[key] if fields else item, source,
                          key if fields or not label else f"{label}.{key}")
              for key, (_, value) in zip(keys, node.value)}
    if fields is None:
        return values
    try:
        return hint(**values)
    except (ValueError, TypeError) as e:  # located at the key it names
        key = _first_named(e, [k.value for k, _ in node.value])
        mark = next((k.start_mark for k, _ in node.value if k.value == key),
                    node.start_mark)
        raise YamlInputError(f"{_where(source, mark)}: {e}") from e


def _first_named(error, names):
    """The one of ``names`` that the message of ``error`` names first (a
    whole word), or None."""
    found = [(match.start(), name) for name in names
             for match in [re.search(rf"\b{re.escape(name)}\b", str(error))]
             if match]
    return min(found)[1] if found else None


def _document(filename, data, source):
    """(root node, source name) of a file or string; the root must be a
    mapping."""
    if data is None:
        text, source = read_text(filename), source or str(filename)
    else:
        text, source = data, source or "<string>"
    root = _compose(text, source)
    if root is None:
        raise YamlInputError(f"{source}:1:1: the document is empty")
    if not isinstance(root, yaml.MappingNode):
        raise YamlInputError(f"{_where(source, root.start_mark)}: expected "
                             f"a mapping of names to values, got "
                             f"{_kind(root)}")
    return root, source


def key_location(filename, *keys):
    """'FILE:LINE:COLUMN' of the deepest of the mapping ``keys`` (from the
    root down) that the YAML file ``filename`` has (its start if it has
    none of them): where a value checked after reading is written."""
    node = _compose(read_text(filename), str(filename))
    mark = None if node is None else node.start_mark
    for key in keys:
        found = [(k, v) for k, v in (
            node.value if isinstance(node, yaml.MappingNode) else ())
            if k.value == key]
        if not found:
            break
        mark, node = found[0][0].start_mark, found[0][1]
    return _where(str(filename), mark)


def error_location(filename, error, schema, *keys):
    """key_location of the field of the dataclass ``schema`` that the
    message of ``error`` names first, under the mapping ``keys``: where
    a value the schema's own checks refused after reading is written."""
    name = _first_named(error, [f.name for f in dataclasses.fields(schema)])
    return key_location(filename, *keys, *([name] if name else []))


def strict_yaml_load(schema, *, filename=None, data=None, child_name=None,
                     what=None, source=None):
    """An instance of ``schema`` (a dataclass, or dict / dict[str, ...]:
    the top-level names in file order) read from a YAML file or string
    (``source`` names a string's file; missing keys keep the dataclass's
    defaults); with ``child_name``, from the mapping under that key.
    Any failure is a YamlInputError "FILE:LINE:COLUMN: <what>: <problem>"
    (what: "cannot read <schema>")."""
    what = what or f"cannot read {getattr(schema, '__name__', 'the file')}"
    try:
        root, source = _document(filename, data, source)
        if child_name is not None:
            found = [v for k, v in root.value if k.value == child_name]
            if not found:
                raise YamlInputError(f"{_where(source, root.start_mark)}: "
                                     f"no key {child_name!r}")
            root = found[0]
        return _typed(root, schema, source, child_name or "")
    except RecursionError as e:
        raise YamlInputError(f"{source or filename}: {what}: nested too "
                             f"deeply") from e
    except YamlInputError as e:
        location, _, problem = str(e).partition(": ")
        raise YamlInputError(f"{location}: {what}: {problem}") from e


def _unique_keys(pairs):
    keys = [key for key, _ in pairs]
    for key in keys:
        if keys.count(key) > 1:
            raise ValueError(f"duplicate key {key!r}")
    return dict(pairs)


def read_json_lines(filename, fields, required=(), limit=64 * MAX_FILE_BYTES):
    """[(line number, record)] of a JSON-lines file of at most ``limit``
    bytes, each record an object of some of ``fields`` ({name: type}; an
    int is accepted for a float) with every ``required`` name; blank lines
    skipped.  YamlInputError "FILE:LINE:COLUMN: problem" otherwise."""
    rows = []
    for number, line in enumerate(read_text(filename, limit).splitlines(),
                                  start=1):
        if not line.strip():
            continue
        where = f"{filename}:{number}"
        try:
            record = json.loads(line, object_pairs_hook=_unique_keys)
        except json.JSONDecodeError as e:
            raise YamlInputError(f"{where}:{e.colno}: not a JSON line: "
                                 f"{e.msg}") from e
        except (ValueError, RecursionError) as e:
            raise YamlInputError(f"{where}:1: {e}") from e
        if not isinstance(record, dict) or not set(required) <= set(
                record) or not set(record) <= set(fields):
            raise YamlInputError(
                f"{where}:1: expected an object of {', '.join(fields)} "
                f"(with {', '.join(required)}), got {line.strip()[:80]}")
        for key, value in record.items():
            kind = fields[key]
            if isinstance(value, bool) != (kind is bool) or not isinstance(
                    value, (int, float) if kind is float else kind):
                raise YamlInputError(
                    f"{where}:1: {key} must be {kind.__name__}, got "
                    f"{value!r:.40}")
        rows.append((number, record))
    return rows
