"""Parameter files checked before rcl reads them (issue 19, item 7).

rcl's YAML parser lets the last of two equal keys win, and looks every parameter up in a list
of the node's parameters one by one: a file of 80,000 unknown keys took it 43 s, one of 616,800
gave no answer in 90 s. So every ``--params-file`` of a node's command line is read here first,
as a stream of YAML events (libyaml, no objects built), and refused with one line for

- a file that is not a regular file of at most ``MAX_BYTES`` (1 MiB; nnref's largest has 4 kB);
- a key given twice in one mapping, or a parameter given twice in one node's section
  (``wall: {stiffness: ...}`` and ``wall.stiffness: ...``);
- a parameter of this node's sections (its name, ``/name``, wildcards ``*`` and ``**``) that it
  does not declare (the first one in the file);
- more than ``MAX_PARAMETERS`` parameters in a file (sections of other nodes included, which
  rcl parses too), a list of more than ``MAX_ITEMS`` values.

The values are left to rcl and ``parameters.declare_config`` (types, ranges); every key and
value quoted in a line is clipped (``clip``).
"""

import os
import stat

import yaml

from nnref.core import schema
from nnref.nodes.runtime.parameters import clip, ConfigurationError

MAX_BYTES = 1 << 20
MAX_PARAMETERS = 1000
MAX_ITEMS = 1000
"""Elements of a list value at most (nnref's longest list parameter has 8; rcl took more than
60 s over a list of 200,000)."""
ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')
"""What rclpy's Node declares itself."""
SECTION = 'ros__parameters'
_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)  # libyaml's parser where PyYAML has it


def params_files(argv):
    """Return the files of every ``--params-file`` in the ``--ros-args`` parts of ``argv``."""
    files, ros, words = [], False, iter(argv)
    for word in words:
        if word == '--ros-args':
            ros = True
        elif word == '--':
            ros = False
        elif ros and word == '--params-file':
            files.append(next(words, None))
    return [f for f in files if f is not None]


def declared_names(node_class):
    """Return the names of every parameter a node class declares (its configuration)."""
    names = set(ROS_PARAMETERS)
    for cls, prefix in ((node_class.CONFIG, node_class.PREFIX), (node_class.OPTIONS, '')):
        if cls is not None:
            names.update(leaf.name for leaf in schema.leaves(cls, prefix))
    return names


def check_params_files(argv, node_name, declared):
    """Check every ``--params-file`` of ``argv`` for node ``node_name``; raise one line.

    declared: the names the node declares (``declared_names``). Raises ConfigurationError.
    """
    for path in params_files(argv):
        check_file(path, node_name, declared)


def _read(path):
    """Return the text of a regular file of at most ``MAX_BYTES`` (fstat of the opened file)."""
    where = f'parameter file {clip(path)}'
    try:
        # O_NONBLOCK: a FIFO without a writer must not block the open; fstat refuses it.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise ConfigurationError(f'cannot read {where}: {exc.strerror}') from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigurationError(f'{where}: not a regular file (a device, FIFO or '
                                     'directory)')
        with os.fdopen(os.dup(fd), 'rb') as f:
            data = f.read(MAX_BYTES + 1)
    finally:
        os.close(fd)
    if len(data) > MAX_BYTES:
        raise ConfigurationError(f'{where}: {max(info.st_size, len(data))} bytes, more than '
                                 f"the {MAX_BYTES} a parameter file may have (nnref's have "
                                 'a few kB)')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise ConfigurationError(f'{where}: not UTF-8 text (byte {exc.start})') from None


def _matches(pattern, name):
    """Return True if a section's node path matches the node's (components; rcl's wildcards).

    ``*`` is one component, ``**`` any number; linear in both (a hostile '/**/**/...').
    """
    reach = {0}  # how many components of name the pattern so far can have matched
    for head in pattern:
        if head == '**':
            reach = set(range(min(reach), len(name) + 1)) if reach else reach
        else:
            reach = {i + 1 for i in reach if i < len(name) and head in ('*', name[i])}
    return len(name) in reach


class _Frame:
    """A mapping or list being read: its key path, and for a mapping its keys so far."""

    def __init__(self, path, mapping, in_list):
        self.path, self.mapping, self.in_list = path, mapping, in_list
        self.keys = set()
        self.key = None  # the key whose value comes next (mappings)
        self.items = 0  # elements so far (lists)


class _File:
    """The parameters of one file, checked as they are read (``check_file``)."""

    def __init__(self, where, node_name, declared):
        self.where, self.node_name, self.declared = where, node_name, declared
        self.count = 0
        self.seen = {}  # node path -> parameter names
        self.stack = []  # the mappings and lists being read, innermost last

    def event(self, event):
        """Take the next YAML event of the file."""
        stack = self.stack
        if isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            stack.pop()
            return
        if not isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent,
                                  yaml.ScalarEvent, yaml.AliasEvent)):
            return  # stream and document boundaries
        line = event.start_mark.line + 1
        top = stack[-1] if stack else None
        if top is not None and top.mapping and top.key is None:
            self.key(top, event, line)
            return
        keys, in_list = (), False
        if top is not None and not top.mapping:
            self.item(top, line)
        if top is not None:
            keys = top.path + (top.key,) if top.mapping else top.path
            in_list = top.in_list or not top.mapping
            top.key = None
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            stack.append(_Frame(keys, isinstance(event, yaml.MappingStartEvent), in_list))
        if not in_list and SECTION in keys and not isinstance(event, yaml.MappingStartEvent):
            self.parameter(keys, line)

    def key(self, frame, event, line):
        """Take the next key of a mapping; refuse a repeated one."""
        if not isinstance(event, yaml.ScalarEvent):
            raise ConfigurationError(f'{self.where}: line {line}: a key that is not a name '
                                     f'{_inside(frame.path)}')
        if event.value in frame.keys:
            raise ConfigurationError(
                f'{self.where}: line {line}: duplicate key {clip(event.value)!r} '
                f'{_inside(frame.path)}(rcl would take the last one)')
        frame.keys.add(event.value)
        frame.key = event.value

    def item(self, frame, line):
        """Count an element of a list; refuse a list longer than ``MAX_ITEMS``."""
        frame.items += 1
        if frame.items > MAX_ITEMS:
            raise ConfigurationError(
                f'{self.where}: line {line}: a list of more than {MAX_ITEMS} values '
                f"{_inside(frame.path)}(nnref's lists have a few)")

    def parameter(self, path, line):
        """Check one parameter given at ``path`` (its keys from the file's root)."""
        at = path.index(SECTION)
        name = '.'.join(path[at + 1:])
        if not name:
            return  # 'ros__parameters: VALUE': rcl's own error
        self.count += 1
        if self.count > MAX_PARAMETERS:
            raise ConfigurationError(
                f'{self.where}: more than {MAX_PARAMETERS} parameters (line {line}); a '
                'parameter file of nnref has fewer than 100')
        node = tuple(part for key in path[:at] for part in key.split('/') if part)
        names = self.seen.setdefault(node, set())
        if name in names:
            raise ConfigurationError(
                f"{self.where}: line {line}: parameter {clip(name)!r} of "
                f"{clip('/'.join(node))} is given twice (rcl would take the last one)")
        names.add(name)
        if name not in self.declared and _matches(node, (self.node_name,)):
            raise ConfigurationError(
                f'{self.where}: line {line}: unknown parameter {clip(name)!r} for node '
                f'{self.node_name} (a typo?)')


def check_file(path, node_name, declared):
    """Check one parameter file for node ``node_name`` (see the module); raise one line.

    A YAML syntax error anywhere is reported first (as rcl would), then the first problem.
    """
    text = _read(path)
    checker = _File(f'parameter file {clip(path)}', node_name, declared)
    problem = None
    try:
        for event in yaml.parse(text, Loader=_LOADER):
            if problem is None:
                try:
                    checker.event(event)
                except ConfigurationError as exc:
                    problem = exc  # the rest is only parsed
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        at = f'line {mark.line + 1}: ' if mark is not None else ''
        reason = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise ConfigurationError(f"Couldn't parse params file {clip(path)}: {at}"
                                 f'{clip(reason)}') from None
    if problem is not None:
        raise problem


def _inside(path):
    return f'in {clip(".".join(path))} ' if path else ''
