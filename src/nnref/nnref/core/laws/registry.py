"""The registry of compensator laws: nnref's own and those of installed packages.

``BUILTIN`` names nnref's laws (method name -> 'module:Class'); a new law of nnref is one module
in ``nnref.core.laws`` and one line here. Another package adds laws through the entry-point
group ``nnref.laws`` (entry-point name = method name), e.g. in its ``pyproject.toml``::

    [project.entry-points.'nnref.laws']
    mylaw = 'mypackage.mylaw:MyLaw'

Once that package is installed, ``compensator.method: mylaw`` runs it in the compensator node,
the in-process graph, ``simulate`` and the study, with its parameters (``Law.SECTIONS``) under
``compensator.<section>.<name>``. A plug-in that cannot be loaded, or that would replace a law
or a configuration section of another, is skipped with one line on stderr; nnref itself keeps
working.
"""

from dataclasses import is_dataclass
from importlib import import_module
from importlib.metadata import entry_points
import re
import sys

from nnref.core.laws.base import Law

ENTRY_POINT_GROUP = 'nnref.laws'
BUILTIN = {
    'repetitive': 'nnref.core.laws.repetitive:RepetitiveLaw',
    'network': 'nnref.core.laws.network:NnrefLaw',
    'paper': 'nnref.core.laws.paper:PaperLaw',
    'pi': 'nnref.core.laws.pi:OuterLoop',
    'action': 'nnref.core.laws.policy:ActionLaw',
    'policy': 'nnref.core.laws.policy:PolicyLaw',
}
"""nnref's own laws: method name -> 'module:Class'."""
NAME = re.compile(r'^[a-z][a-z0-9_]*$')
RESERVED_SECTIONS = ('mode', 'method', 'gains', 'contact_threshold', 'link_lengths', 'period',
                     'envelope')
"""The compensator's own configuration fields: no law section may take their names."""


def _load(reference):
    module, _, name = reference.partition(':')
    return getattr(import_module(module), name)


def _problem(name, law, sections):
    """Return why ``law`` cannot be registered as ``name`` next to ``sections``, or None."""
    if not NAME.match(name):
        return 'a method name needs lower-case letters, digits and _'
    if not (isinstance(law, type) and issubclass(law, Law)):
        return 'it is not a subclass of nnref.core.laws.base.Law'
    if not isinstance(law.SECTIONS, dict):
        return 'its SECTIONS is not a dict'
    for section, config in law.SECTIONS.items():
        if not (isinstance(section, str) and NAME.match(section)) or section in RESERVED_SECTIONS:
            return f'its section name {section!r} is not available'
        if not (is_dataclass(config) and isinstance(config, type)):
            return f'its section {section!r} is not a configuration dataclass'
        if sections.get(section, config) is not config:
            return f"its section {section!r} is another law's"
    return None


def load_laws(group=ENTRY_POINT_GROUP):
    """Return {method name: law class}: ``BUILTIN`` first, then the plug-ins of ``group``."""
    laws = {name: _load(reference) for name, reference in BUILTIN.items()}
    sections = {s: c for law in laws.values() for s, c in law.SECTIONS.items()}
    for point in sorted(entry_points(group=group), key=lambda p: p.name):
        if point.name in laws:
            problem = 'a law of that name exists'
        else:
            try:
                law = point.load()
            except Exception as exc:  # noqa: BLE001 - a broken plug-in must not break nnref
                problem = f'{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ""}'
            else:
                problem = _problem(point.name, law, sections)
        if problem is not None:
            print(f'nnref: law plug-in {point.name!r} ({point.value}) skipped: {problem}',
                  file=sys.stderr)
            continue
        laws[point.name] = law
        sections.update(law.SECTIONS)
    return laws


LAWS = load_laws()
"""Every law this installation has: method name -> class (built-ins, then plug-ins)."""


def sections():
    """Return {section name: configuration class} of every registered law, in first-use order."""
    out = {}
    for law in LAWS.values():
        for name, config in law.SECTIONS.items():
            out.setdefault(name, config)
    return out
