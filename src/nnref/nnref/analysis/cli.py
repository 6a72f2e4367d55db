"""Command line: ros2 run nnref analyze BAG [BAG...] [--json] [--figures DIR] [--label NAME]."""

import argparse
import sys

from nnref.analysis.kinematics import LINK_LENGTHS
from nnref.analysis.metrics import CONTACT_THRESHOLD_N
from nnref.analysis.reader import BagError
from nnref.analysis.report import (
    analyze_bag,
    format_claims,
    format_markdown,
    format_table,
    to_json,
)


def build_parser():
    """Return the argument parser of the analyze command."""
    parser = argparse.ArgumentParser(
        prog='analyze', description='Force/position tracking metrics and figures of MCAP bags.')
    parser.add_argument('bags', nargs='+', metavar='BAG', help='.mcap files')
    parser.add_argument('--json', action='store_true', help='print JSON instead of a table')
    parser.add_argument('--figures', metavar='DIR', help='write PNG figures to DIR')
    parser.add_argument('--markdown', metavar='FILE', help='also write the table as Markdown')
    parser.add_argument('--claims', metavar='FILE',
                        help='also write the demo claims check (needs bags labelled nominal, '
                             'uncertain, compensated) as Markdown')
    parser.add_argument('--label', action='append', metavar='NAME',
                        help='name of a bag in table and legends (once per bag, in order)')
    parser.add_argument('--contact-threshold', type=float, default=CONTACT_THRESHOLD_N,
                        metavar='N', help='force x that counts as contact [N] (default 0.5)')
    parser.add_argument('--desired-force', type=float, metavar='N',
                        help='desired force [N] instead of /controller/target_wrench')
    parser.add_argument('--link-lengths', type=float, nargs=2, default=LINK_LENGTHS,
                        metavar=('L1', 'L2'), help='arm link lengths [m] (default 0.4 0.4)')
    return parser


def _fail(message):
    print(f'analyze: error: {message}', file=sys.stderr)
    raise SystemExit(1)


VOID_STATUS = 3
"""Exit status when a bag is void (its table says so): a second publisher on a plant topic."""


def main(argv=None):
    """Analyse bags; print a table (or JSON); exit 1 with one line on bad input.

    Exit ``VOID_STATUS`` after writing everything when a run is void (one line per bag).
    """
    args = build_parser().parse_args(argv)
    labels = args.label or []
    if labels and len(labels) != len(args.bags):
        _fail(f'{len(labels)} --label for {len(args.bags)} bags: give one per bag')
    reports = []
    for index, path in enumerate(args.bags):
        try:
            reports.append(analyze_bag(
                path, label=labels[index] if labels else None,
                contact_threshold=args.contact_threshold, desired_force=args.desired_force,
                link_lengths=tuple(args.link_lengths)))
        except BagError as error:
            _fail(str(error))
    for report in reports:
        if report.note:
            print(f'analyze: {report.path}: {report.note}', file=sys.stderr)
    print(to_json(reports) if args.json else format_table(reports), end='\n' if args.json else '')
    outputs = [(args.markdown, format_markdown)]
    if args.claims:
        if {'nominal', 'uncertain', 'compensated'} - {r.label for r in reports}:
            _fail('--claims needs bags labelled nominal, uncertain and compensated')
        outputs.append((args.claims, format_claims))
    for path, formatter in outputs:
        if not path:
            continue
        try:
            with open(path, 'w', encoding='utf-8') as f:
                f.write(formatter(reports))
        except OSError as error:
            _fail(f'cannot write {path}: {error.strerror}')
    if args.figures:
        from nnref.analysis.figures import write_figures

        try:
            paths = write_figures([(r.label, r.signals) for r in reports], args.figures)
        except OSError as error:
            _fail(f'cannot write figures to {args.figures}: {error.strerror}')
        if not args.json:
            print('figures: ' + ', '.join(paths))
    for report in reports:
        if report.void:
            print(f'analyze: {report.path}: the run is void: {report.void}', file=sys.stderr)
    return VOID_STATUS if any(r.void for r in reports) else 0


if __name__ == '__main__':
    sys.exit(main())
