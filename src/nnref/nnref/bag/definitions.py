"""Full message definition text in the rosbag2 / MCAP 'ros2msg' format.

The text is the root type's .msg file followed, for every dependency (depth first, each type
once, dependencies of a type in sorted order), by a line of 80 '=', a line 'MSG: pkg/Type' and
that type's .msg file, exactly as rosbag2's LocalMessageDefinitionSource assembles it. The .msg
files are found through the ament index.
"""

import functools
import os
import re

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError

SEPARATOR = '=' * 80
PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring',
))
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_TYPE_NAME = re.compile(r'^([a-zA-Z]\w*)/(?:(msg)/)?([a-zA-Z]\w*)$')
_STAMP_TYPES = frozenset(('std_msgs/Header', 'builtin_interfaces/Time'))


class DefinitionError(LookupError):
    """A message type name is malformed or its .msg file is not in the ament index."""


def split_type_name(type_name):
    """Split 'pkg/msg/Type' or 'pkg/Type' into (package, type)."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise DefinitionError(f'not a message type name: {type_name!r}')
    return match.group(1), match.group(3)


@functools.lru_cache(maxsize=None)
def msg_file_text(type_name):
    """Return the text of the .msg file of a type, found through the ament index."""
    package, name = split_type_name(type_name)
    try:
        share = get_package_share_directory(package)
    except (PackageNotFoundError, ValueError) as error:
        raise DefinitionError(
            f'package {package!r} of {type_name} is not in the ament index '
            f'(AMENT_PREFIX_PATH)') from error
    path = os.path.join(share, 'msg', name + '.msg')
    try:
        with open(path, encoding='utf-8') as stream:
            return stream.read()
    except OSError as error:
        raise DefinitionError(f'no message definition for {type_name}: {path}') from error


def dependencies(text, package):
    """Return the sorted non-primitive field types ('pkg/Type') of a .msg text."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


@functools.lru_cache(maxsize=None)
def message_definition(type_name):
    """Return the full definition text of a type with all its dependencies (rosbag2 format)."""
    seen = set()

    def append(name, depth):
        if depth <= 0:
            raise DefinitionError(f'definition of {type_name} nests too deep')
        text = msg_file_text(name)
        package, _ = split_type_name(name)
        for dependency in dependencies(text, package):
            if dependency not in seen:
                seen.add(dependency)
                text += f'\n{SEPARATOR}\nMSG: {dependency}\n' + append(dependency, depth - 1)
        return text

    return append(type_name, 50)


def first_field_is_stamp(type_name):
    """Say whether the CDR payload of a type starts with a time stamp (Header or Time first).

    For such types the stamp is the first 8 bytes after the 4-byte encapsulation header.
    """
    package, _ = split_type_name(type_name)
    for line in msg_file_text(type_name).splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        if '/' not in field_type and field_type not in PRIMITIVE_TYPES:
            field_type = f'{package}/{field_type}'
        return field_type in _STAMP_TYPES
    return False
