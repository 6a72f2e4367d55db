"""One bag to a report (signals + metrics), several reports to a table or JSON."""

import dataclasses
import json
import os

from nnref.analysis.integrity import void_reason
from nnref.analysis.kinematics import LINK_LENGTHS
from nnref.analysis.metrics import compute_metrics, CONTACT_THRESHOLD_N
from nnref.analysis.reader import BagError, read_bag
from nnref.analysis.selection import select_used
from nnref.analysis.signals import extract_signals
from nnref.lockstep import topics

NEEDED_TOPICS = (topics.WRENCH, topics.TARGET_WRENCH, topics.JOINT_STATES,
                 topics.DESIRED_TRAJECTORY, topics.REFERENCE_TRAJECTORY, topics.CORRECTION,
                 topics.DIAGNOSTICS)


@dataclasses.dataclass
class BagReport:
    """What the analysis knows about one bag."""

    label: str
    path: str
    truncated: bool
    recovered: int
    note: str
    signals: object
    metrics: object
    ignored: dict = dataclasses.field(default_factory=dict)
    """Topic -> {reason: count} of messages the graph did not use (left out of the metrics)."""
    void: str = ''
    """Why the run is void ('' when it is not): ``integrity.void_reason``."""

    def to_dict(self):
        """Return a JSON-ready dict (without the signals)."""
        return {'label': self.label, 'path': self.path, 'truncated': self.truncated,
                'recovered_messages': self.recovered, 'note': self.note, 'void': self.void,
                'ignored_messages': self.ignored, 'metrics': self.metrics.to_dict()}


def analyze_bag(path, *, label=None, contact_threshold=CONTACT_THRESHOLD_N,
                desired_force=None, link_lengths=LINK_LENGTHS):
    """Read one bag and compute its metrics; raise BagError naming the problem."""
    bag = read_bag(path, topics=NEEDED_TOPICS)
    used = select_used(bag.messages, link_lengths)  # only what the graph used (issue 16)
    signals = extract_signals(dataclasses.replace(bag, messages=used.messages), link_lengths)
    try:
        metrics = compute_metrics(signals, contact_threshold=contact_threshold,
                                  desired_force=desired_force)
    except ValueError as error:
        raise BagError(f'{bag.path}: {error}; pass a desired force') from None
    label = label or os.path.splitext(os.path.basename(bag.path))[0]
    note = '; '.join(filter(None, (bag.truncation_note(), used.note())))
    return BagReport(label=label, path=bag.path, truncated=bag.truncated,
                     recovered=bag.recovered, note=note, signals=signals, metrics=metrics,
                     ignored=used.ignored, void=void_reason(bag.messages.get(topics.DIAGNOSTICS,
                                                                              [])))


ROWS = (
    ('duration', 'duration [s]', 'time'),
    ('desired_force', 'desired force [N]', 'force'),
    ('first_contact_time', 'first contact [s]', 'time'),
    ('peak_force', 'peak force [N]', 'force'),
    ('peak_time', 'peak at [s]', 'time'),
    ('overshoot_percent', 'overshoot [%]', 'percent'),
    ('band_entry_5', 'enters ±5 % [s]', 'time'),
    ('settling_time_5', 'settled ±5 % [s]', 'settle'),
    ('stays_5', 'stays from entry ±5 %', 'bool'),
    ('band_entry_2', 'enters ±2 % [s]', 'time'),
    ('settling_time_2', 'settled ±2 % [s]', 'settle'),
    ('stays_2', 'stays from entry ±2 %', 'bool'),
    ('force_rms_error_after_settling', 'force RMS err after settling [N]', 'force'),
    ('force_max_error_after_settling', 'force max err after settling [N]', 'force'),
    ('force_rms_error_last_second', 'force RMS err last 1 s [N]', 'force'),
    ('force_max_error_last_second', 'force max err last 1 s [N]', 'force'),
    ('y_rms_error', 'y RMS err [mm]', 'mm'),
    ('y_max_error', 'y max err [mm]', 'mm'),
    ('y_rms_error_after_0_5', 'y RMS err after 0.5 s [mm]', 'mm'),
    ('y_max_error_after_0_5', 'y max err after 0.5 s [mm]', 'mm'),
    ('phi_f_range', 'phi_f range', 'range'),
    ('phi_p_range', 'phi_p range', 'range'),
    ('contact_losses', 'contact losses', 'int'),
)


def _format(value, kind):
    if value is None:
        return 'never' if kind == 'settle' else '-'
    if kind == 'bool':
        return 'yes' if value else 'no'
    if kind == 'int':
        return str(value)
    if kind == 'range':
        return f'[{value[0]:.4g}, {value[1]:.4g}]'
    if kind == 'mm':
        return f'{value * 1e3:.3f}'
    if kind == 'percent':
        return f'{value:.1f}'
    return f'{value:.3f}'


VOID_ROW = 'run'
"""The first row of a table with a void run: per bag 'VOID (why)' or 'valid'."""


def _void_cells(reports):
    """Return the cells of the void row, or None when every run is valid."""
    if not any(r.void for r in reports):
        return None
    return [f'VOID ({r.void})' if r.void else 'valid' for r in reports]


def format_table(reports):
    """Return the metrics of several bags side by side as a plain-text table.

    A void run (``BagReport.void``) adds a first row saying so.
    """
    header = ['metric'] + [report.label for report in reports]
    rows = [header]
    void = _void_cells(reports)
    if void:
        rows.append([VOID_ROW] + void)
    for key, title, kind in ROWS:
        rows.append([title] + [_format(getattr(r.metrics, key), kind) for r in reports])
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    lines = []
    for index, row in enumerate(rows):
        cells = [row[0].ljust(widths[0])] + [c.rjust(w) for c, w in zip(row[1:], widths[1:])]
        lines.append('  '.join(cells).rstrip())
        if index == 0:
            lines.append('  '.join('-' * w for w in widths))
    notes = [f'{r.label}: {r.note}' for r in reports if r.note]
    return '\n'.join(notes + lines) + '\n'


def format_markdown(reports):
    """Return the metrics of several bags side by side as a Markdown table (void: a row)."""
    lines = ['| metric | ' + ' | '.join(r.label for r in reports) + ' |',
             '|---|' + '---:|' * len(reports)]
    void = _void_cells(reports)
    if void:
        lines.append(f'| {VOID_ROW} | ' + ' | '.join(f'**{c}**' if c != 'valid' else c
                                                    for c in void) + ' |')
    for key, title, kind in ROWS:
        cells = [_format(getattr(r.metrics, key), kind) for r in reports]
        lines.append(f'| {title} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def _verdict(ok):
    return 'met' if ok else '**not met**'


def format_claims(reports):
    """Return the demo's acceptance claims, checked on nominal/uncertain/compensated reports.

    The claims are those of the paper reproduction (README 'Results'): first contact at
    0.13 +- 0.03 s, nominal force within +-1 N after settling into +-5 %, y RMS <= 1 mm after
    0.5 s; compensated: the targets of the robustness work, force RMS over the last second
    <= min(0.5 N, uncertain's) and y RMS after 0.5 s <= min(0.5 mm, 0.2 x uncertain's). With
    the harsh pair (unknown_model, unknown_model_compensated) also its claims.
    """
    m = {r.label: r.metrics for r in reports}
    nom, unc, com = m['nominal'], m['uncertain'], m['compensated']
    f_ratio = unc.force_rms_error_last_second / com.force_rms_error_last_second
    y_ratio = unc.y_rms_error_after_0_5 / com.y_rms_error_after_0_5
    settle_5, settle_2 = ('never' if t is None else f'{t:.3f} s'
                          for t in (com.settling_time_5, com.settling_time_2))
    rows = [
        ('nominal: first contact at about 0.13 s (± 0.03 s)',
         f'{nom.first_contact_time:.3f} s', abs(nom.first_contact_time - 0.13) <= 0.03),
        ('nominal: force within ±1 N of 20 N once settled',
         'never settled into ±5 %' if nom.settling_time_5 is None else
         f'max error {nom.force_max_error_after_settling:.2f} N after '
         f'{nom.settling_time_5:.3f} s',
         nom.settling_time_5 is not None and nom.force_max_error_after_settling <= 1.0),
        ('nominal: RMS y error after 0.5 s ≤ 1 mm', f'{1e3 * nom.y_rms_error_after_0_5:.3f} mm',
         nom.y_rms_error_after_0_5 <= 1e-3),
        ('uncertain: force and y tracking clearly degraded (Figs. 7, 9)',
         f'force RMS {unc.force_rms_error_last_second:.3f} N (nominal '
         f'{nom.force_rms_error_last_second:.3f} N); y RMS {1e3 * unc.y_rms_error_after_0_5:.1f}'
         f' mm (nominal {1e3 * nom.y_rms_error_after_0_5:.3f} mm)',
         unc.force_rms_error_last_second > 10 * nom.force_rms_error_last_second
         and unc.y_rms_error_after_0_5 > 10 * nom.y_rms_error_after_0_5),
        ("compensated: RMS force error over the last second ≤ 0.5 N and ≤ uncertain's",
         f'{com.force_rms_error_last_second:.3f} N, {f_ratio:.1f}× smaller',
         com.force_rms_error_last_second <= 0.5 and f_ratio >= 1.0),
        ("compensated: RMS y error after 0.5 s ≤ 0.5 mm and ≤ 0.2 × uncertain's",
         f'{1e3 * com.y_rms_error_after_0_5:.3f} mm, {y_ratio:.0f}× smaller',
         com.y_rms_error_after_0_5 <= 0.5e-3 and y_ratio >= 5.0),
        ('"the force overshoot is settled down within 0.5 seconds" (Fig. 7), ±5 % band',
         f'inside ±5 % for good from {settle_5}',
         com.settling_time_5 is not None and com.settling_time_5 <= 0.5),
        ('the same, ±2 % band', f'inside ±2 % for good from {settle_2}',
         com.settling_time_2 is not None and com.settling_time_2 <= 0.5),
    ]
    if {'unknown_model', 'unknown_model_compensated'} <= set(m):
        rows += _harsh_claims(m['unknown_model'], m['unknown_model_compensated'])
    void = [r.label for r in reports if r.void]
    if void:
        rows.insert(0, ('every run valid (no second publisher on a plant topic)',
                        f"void: {', '.join(void)}", False))
    lines = ['| claim | measured | |', '|---|---|---|']
    lines += [f'| {claim} | {measured} | {_verdict(ok)} |' for claim, measured, ok in rows]
    return '\n'.join(lines) + '\n'


def _harsh_claims(unk, com):
    """Return the claims of the harsh pair (issues 12 and 13): degraded, then restored."""
    f_ratio = unk.force_rms_error_last_second / com.force_rms_error_last_second
    return [
        ('unknown_model: force "much degraded" (Sec. V-C), RMS over the last second ≥ 5 N',
         f'{unk.force_rms_error_last_second:.2f} N; y RMS after 0.5 s '
         f'{1e3 * unk.y_rms_error_after_0_5:.1f} mm', unk.force_rms_error_last_second >= 5.0),
        ("unknown_model_compensated: RMS force error over the last second ≤ 0.5 N and ≥ 10× "
         "smaller than unknown_model's",
         f'{com.force_rms_error_last_second:.3f} N, {f_ratio:.0f}× smaller',
         com.force_rms_error_last_second <= 0.5 and f_ratio >= 10.0),
        ('unknown_model_compensated: RMS y error after 0.5 s ≤ 0.5 mm',
         f'{1e3 * com.y_rms_error_after_0_5:.3f} mm', com.y_rms_error_after_0_5 <= 0.5e-3),
        ('unknown_model_compensated: no contact loss', f'{com.contact_losses}',
         com.contact_losses == 0),
    ]


def to_json(reports):
    """Return the reports as JSON text."""
    return json.dumps({'bags': [report.to_dict() for report in reports]}, indent=2)
