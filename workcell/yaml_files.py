"""The one reader of the project's YAML files (scenarios, the assembly catalogue).

PyYAML's safe loader builds plain data but trusts the file's size and shape; this reader
bounds them before anything else looks at the data: the file's size, its nesting depth,
the number of aliases and how far they expand (a few lines of anchors can stand for
billions of nodes), and it refuses a key given twice in one mapping (YAML keeps the last
one silently), naming its line. A file that is binary or not UTF-8 is named as such.
Every refusal is a :class:`~workcell._checks.ScenarioError` that starts with the file.
"""

from __future__ import annotations

import hashlib

from pathlib import Path

import yaml

from workcell._checks import ScenarioError
from workcell.errors import UserError, cut
from workcell.reading import read_bounded

__all__ = ["read_yaml", "file_version", "FileCache", "MAX_YAML_BYTES", "MAX_YAML_DEPTH", "MAX_YAML_ALIASES", "MAX_YAML_NODES"]

MAX_YAML_BYTES = 1 << 20  # a scenario is a few kB; the catalogue too
MAX_YAML_DEPTH = 32  # ours nest four deep
MAX_YAML_ALIASES = 100
MAX_YAML_NODES = 100_000  # nodes with every alias expanded
_MERGE_TAG = "tag:yaml.org,2002:merge"
_MAX_VERSIONED_BYTES = 64 << 20  # the largest file a cache keys on: YAML, meshes


class _BoundedLoader(yaml.SafeLoader):
    """A safe loader that counts depth and aliases while composing and refuses
    duplicate keys while constructing."""

    def __init__(self, stream, where: str):
        super().__init__(stream)
        self.where = where
        self.depth = 0
        self.aliases = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_YAML_ALIASES:
                raise ScenarioError(f"{self.where}: line {self.peek_event().start_mark.line + 1}: more than "
                                    f"{MAX_YAML_ALIASES} aliases (*name); write the values out")
            return super().compose_node(parent, index)
        self.depth += 1
        try:
            if self.depth > MAX_YAML_DEPTH:
                raise ScenarioError(f"{self.where}: line {self.peek_event().start_mark.line + 1}: nested more "
                                    f"than {MAX_YAML_DEPTH} levels deep; this is not a file lfd reads")
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1

    def construct_mapping(self, node, deep=False):
        first_line = {}
        for key_node, _ in node.value:
            if key_node.tag == _MERGE_TAG or not isinstance(key_node, yaml.ScalarNode):
                continue
            key = (key_node.tag, key_node.value)
            line = key_node.start_mark.line + 1
            if key in first_line:
                raise ScenarioError(f"{self.where}: line {line}: key {cut(key_node.value)} is given twice "
                                    f"(first on line {first_line[key]}); keep one")
            first_line[key] = line
        return super().construct_mapping(node, deep)


class _DrakeTagsLoader(_BoundedLoader):
    """The bounded loader that also reads Drake's schema tags (``!Rpy``, ``!AngleAxis``,
    ...) as the plain values they tag: model-directives files use them."""


def _tagged(loader, suffix, node):
    if isinstance(node, yaml.MappingNode):
        return loader.construct_mapping(node, deep=True)
    if isinstance(node, yaml.SequenceNode):
        return loader.construct_sequence(node, deep=True)
    return loader.construct_scalar(node)


_DrakeTagsLoader.add_multi_constructor("!", _tagged)


def _expanded_size(node, where: str, sizes: dict, open_nodes: set) -> int:
    """The number of nodes under ``node`` with every alias expanded (memoised)."""
    key = id(node)
    if key in sizes:
        return sizes[key]
    if key in open_nodes:
        raise ScenarioError(f"{where}: line {node.start_mark.line + 1}: an alias refers to a value that "
                            f"contains it (a recursive structure); write the values out")
    open_nodes.add(key)
    children = []
    if isinstance(node, yaml.SequenceNode):
        children = node.value
    elif isinstance(node, yaml.MappingNode):
        children = [n for pair in node.value for n in pair]
    total = 1
    for child in children:
        total += _expanded_size(child, where, sizes, open_nodes)
        if total > MAX_YAML_NODES:
            raise ScenarioError(f"{where}: its aliases expand to more than {MAX_YAML_NODES} values; "
                                f"this is not a file lfd reads")
    open_nodes.discard(key)
    sizes[key] = total
    return total


def _text(path: Path, what: str) -> str:
    """The file's text: bounded in size, UTF-8, not binary."""
    raw = read_bounded(path, what=what, limit=MAX_YAML_BYTES, error=ScenarioError,
                       too_large=f"a {what} is a few kB of YAML")
    if b"\0" in raw:
        raise ScenarioError(f"{path}: a binary file (it holds NUL bytes), not a {what} (YAML text)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {err.start} is {raw[err.start]:#04x}); "
                            f"save the {what} as UTF-8") from err


def read_yaml(path: str | Path, what: str = "YAML file", drake_tags: bool = False):
    """The plain data of the YAML file ``path`` (``what`` names it in messages); with
    ``drake_tags``, Drake's schema tags (``!Rpy``) are read as the values they tag.

    Raises
    ------
    ScenarioError
        The file is missing, a folder, too large, binary, not UTF-8, not valid YAML,
        nested too deep, has too many aliases or aliases that expand too far, or gives
        a key twice in one mapping; the message starts with the file and names the line.
    """
    path = Path(path)
    where = str(path)
    text = _text(path, what)
    loader = None
    try:
        loader = (_DrakeTagsLoader if drake_tags else _BoundedLoader)(text, where)
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node, where, {}, set())
        return loader.construct_document(node)
    except yaml.YAMLError as err:
        problem = " ".join(str(err).replace('"<unicode string>", ', "").split())
        raise ScenarioError(f"{where}: not valid YAML: {problem[:300]}") from err
    finally:
        if loader is not None:
            loader.dispose()


def file_version(path: str | Path) -> tuple:
    """What tells one version of the file ``path`` from another: (path, digest of its
    bytes), or (path, None) for a file that cannot be read. A cache of what was read from
    a file keys on it, so an edited file is read again (even within the file system's
    time resolution, and whatever its size)."""
    try:
        data = read_bounded(path, what="file", limit=_MAX_VERSIONED_BYTES)
    except UserError:  # gone, a pipe, a device, too large: never the version read before
        return str(path), None
    return str(path), hashlib.blake2b(data, digest_size=16).digest()


class FileCache:
    """Values read from files, each read again only when a file it was read from has
    changed (:func:`file_version`)."""

    def __init__(self):
        self._entries: dict = {}  # path -> (versions of the files it was read from, value)

    def get(self, path, read, also=lambda value: ()):
        """``read(path)``, or what it gave before if neither ``path`` nor the files
        ``also(value)`` names (say, a catalogue's meshes) have changed since. A
        refusal (an exception) is not kept: it is read again the next time."""
        version = file_version(path)  # before reading: an edit while it is read is read next time
        hit = self._entries.get(version[0])
        readable = hit is not None and all(v[1] is not None for v in hit[0])  # an unreadable file is no version
        if readable and hit[0][0] == version and all(file_version(v[0]) == v for v in hit[0][1:]):
            return hit[1]
        value = read(path)
        self._entries[version[0]] = ([version, *(file_version(f) for f in also(value))], value)
        return value
