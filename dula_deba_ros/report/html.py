"""``report.html``: one self-contained page (inline CSS, figures as base64 PNG, no links out).

Sections: the recording and settings; scores per method; scores over time (Fig. 7 of the
paper); deviation of the rounded surrogates from the exact scores (Fig. 8); time in each
action and risk level; the worst moments with their part scores; the joints the gradient says
to change first, with gradient arrows at the worst moments (Fig. 9); joints outside the range
of motion.
"""
import base64
import datetime
import html
import pathlib
from typing import Mapping

import numpy as np

from dula_deba_ros.ergonomics.reba import REBA_PARTS
from dula_deba_ros.ergonomics.rula import RULA_PARTS
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.report import figures
from dula_deba_ros.report.ranking import BLOCK, MAX_ROWS

STYLE = """
body{font-family:sans-serif;margin:2em auto;max-width:1100px;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em;font-size:0.85em}
th,td{border:1px solid #ccc;padding:3px 7px;text-align:right}
th{background:#f0f0f0}td.l,th.l{text-align:left}
img{max-width:100%}.note{color:#666;font-size:0.85em}
"""
NAMES = {'rula': 'RULA', 'reba': 'REBA', 'dula': 'DULA', 'deba': 'DEBA'}
SURROGATE_OF = {'rula': 'dula', 'reba': 'deba'}
# How many joints the ranking tables list.
RANKED_JOINTS = 6


def _e(value) -> str:
    return html.escape(str(value))


def _table(header, rows, left: int = 1) -> str:
    """A table; ``header`` None: none (a list of name and value rows)."""
    def cells(tag, values):
        return ''.join(f'<{tag}{" class=l" if i < left else ""}>{_e(v)}</{tag}>'
                       for i, v in enumerate(values))
    return ('<table>' + ('' if header is None else '<tr>' + cells('th', header) + '</tr>')
            + ''.join('<tr>' + cells('td', row) + '</tr>' for row in rows) + '</table>')


def _image(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode('ascii')
    return f'<p><img alt="{_e(alt)}" src="data:image/png;base64,{data}"></p>'


def render_figures(acc, summary: Mapping, surrogates: Mapping, task: TaskParameters) -> dict:
    """Return figure name to PNG bytes: scores, deviation, levels, joints, gradient_arrows."""
    series = acc.envelope.series()
    methods = summary['methods']
    drawn = {
        'scores': figures.scores_figure(series, acc.envelope.width),
        'deviation': figures.deviation_figure(
            series, {k: methods[k]['deviation']['worse'] for k in ('dula', 'deba')}),
        'levels': figures.levels_figure(methods),
        'joints': figures.ranking_figure(summary['joints_to_change']),
    }
    # The surrogates' gradients at the worst moment of each method.
    panels = []
    for method, color in (('rula', 'tab:blue'), ('reba', 'tab:red')):
        worst = summary['worst_moments'][method]
        if not worst:
            continue
        moment = worst[0]
        kind = SURROGATE_OF[method]
        angles_deg = np.array(list(moment['angles_deg'].values()))
        result = surrogates[kind].evaluate(np.deg2rad(angles_deg), task)
        panels.append({'angles_rad': np.deg2rad(angles_deg), 'gradient': result.gradient,
                       'color': color,
                       'title': f"{NAMES[kind]} at t = {moment['time_s']:.2f} s "
                                f"({NAMES[method]} {moment['score']})"})
    if panels:
        from dula_deba_ros.report.stick_figure import gradient_figure
        drawn['gradient_arrows'] = gradient_figure(panels)
    return {name: figures.png_bytes(figure) for name, figure in drawn.items()}


def _methods_table(summary: Mapping) -> str:
    rows = []
    for name in ('rula', 'dula', 'reba', 'deba'):
        entry = summary['methods'][name]
        levels = ', '.join(f"{lv['level']}: {100 * lv['share']:.1f} %" for lv in entry['levels']
                           if lv['frames'])
        deviation = entry.get('deviation', {}).get('worse')
        agreement = f"{100 * deviation['exact_share']:.1f} %" if deviation else ''
        rows.append((NAMES[name] + (' (rounded)' if name in ('dula', 'deba') else ''),
                     f"{entry['mean']:.2f}", entry['max'], levels, agreement))
    return _table(('method', 'mean', 'max', 'frames per level', 'equal to exact'), rows)


def _levels_table(summary: Mapping) -> str:
    rows = []
    for name in ('rula', 'dula', 'reba', 'deba'):
        for level in summary['methods'][name]['levels']:
            rows.append((NAMES[name], level['level'], level['name'], level['frames'],
                         f"{level['seconds']:.2f}", f"{100 * level['share']:.1f}"))
    return _table(('method', 'level', 'meaning', 'frames', 'seconds', '%'), rows, left=3)


def _moments_table(summary: Mapping, method: str) -> str:
    parts = RULA_PARTS if method == 'rula' else REBA_PARTS
    header = ('time (s)', 'frame', NAMES[method], 'side', 'level',
              NAMES[SURROGATE_OF[method]], 'rounded') + parts
    rows = [(f"{m['time_s']:.3f}", m['frame'], m['score'], m['side'], m['level'],
             f"{m['surrogate']:.2f}", m['surrogate_rounded'], *(m['parts'][p] for p in parts))
            for m in summary['worst_moments'][method]]
    return _table(header, rows, left=0)


def _ranking_table(summary: Mapping, kind: str) -> str:
    entry = summary['joints_to_change'][kind]
    rows = [(j['joint'], j['direction'], f"{j['per_tenth_range']:.3f}",
             f"{100 * j['agreement']:.0f} %", f"{j['mean_angle_deg']:.1f}",
             f"{j['typical_range_deg']:.0f}") for j in entry['joints'][:RANKED_JOINTS]]
    exact = 'RULA' if kind == 'dula' else 'REBA'
    intro = (f"<p>{NAMES[kind]} gradient averaged over {entry['frames']} frames with {exact} "
             f"{', '.join(map(str, entry['high_scores']))} (the two highest scores; at most "
             f'{MAX_ROWS} evenly spaced frames of each {BLOCK:,} are differentiated).</p>')
    return intro + _table(('joint', 'to lower the score', 'score change per 10 % of range',
                           'frames agreeing', 'mean angle (deg)', 'range (deg)'), rows)


def render_html(summary: Mapping, pngs: Mapping) -> str:
    """Return the report page."""
    title = summary['title'] or f"Ergonomic report: {pathlib.Path(summary['source']).name}"
    task = {k: v for k, v in summary['task'].items() if v is not None}
    info = _table(None, [
        ('recording', summary['source']), ('kind', summary['kind']),
        ('frames', summary['frames']), ('duration (s)', f"{summary['duration_s']:.3f}"),
        ('frame period (s)', f"{summary['frame_period_s']:.5f}"),
        ('task parameters', ', '.join(f'{k}={v}' for k, v in task.items())),
        ('thresholds (deg)', ', '.join(f'{k.removesuffix("_deg")}={v:g}'
                                       for k, v in summary['thresholds'].items())),
        ('per-frame task columns', ', '.join(summary['task_columns']) or 'none'),
        ('neutral joints (scored at 0)', ', '.join(summary['neutral']) or 'none'),
        ('generated', datetime.datetime.now().isoformat(timespec='seconds'))], left=2)
    parts = [f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>{_e(title)}</title>'
             f'<style>{STYLE}</style></head><body><h1>{_e(title)}</h1>', info]
    if not summary['surrogates_share_thresholds']:
        parts.append('<p class=note>The thresholds differ from those the surrogates were '
                     'trained with; DULA and DEBA follow their own.</p>')
    parts += ['<h2>Scores</h2>', _methods_table(summary),
              '<h2>Scores over time</h2>', _image(pngs['scores'], 'scores over time'),
              '<p class=note>Exact: the RULA and REBA worksheets. Rounded and continuous: '
              'the DULA and DEBA networks (worse side).</p>',
              '<h2>Deviation of the rounded surrogates</h2>',
              _image(pngs['deviation'], 'deviation'),
              '<h2>Time in each action / risk level</h2>', _image(pngs['levels'], 'levels'),
              _levels_table(summary), '<h2>Worst moments</h2>']
    for method in ('rula', 'reba'):
        parts += [f'<h3>{NAMES[method]}</h3>', _moments_table(summary, method)]
    parts += ['<h2>Joints to change first</h2>', _image(pngs['joints'], 'joint ranking')]
    parts += [_ranking_table(summary, kind) for kind in ('dula', 'deba')]
    if 'gradient_arrows' in pngs:
        parts += ['<h3>Gradient arrows at the worst moments</h3>',
                  _image(pngs['gradient_arrows'], 'gradient arrows')]
    rom = summary['range_of_motion']
    parts += ['<h2>Range of motion</h2>',
              f"<p>{rom['frames_outside']} of {summary['frames']} frames have a joint outside "
              'the default range of motion; they are scored as recorded.</p>',
              _table(('joint', 'frames outside'), sorted(rom['joints'].items())),
              '</body></html>']
    return '\n'.join(parts) + '\n'


def write_outputs(acc, summary: Mapping, out_dir: pathlib.Path, options, surrogates: Mapping
                  ) -> tuple:
    """Write ``report.html`` (if asked) and the PNG figures (if ``options.figures_dir``).

    Returns:
        ``(html_path or None, figure paths)``.
    """
    task = TaskParameters.from_mapping(dict(options.task))
    pngs = render_figures(acc, summary, surrogates, task)
    html_path = None
    if options.html:
        html_path = pathlib.Path(out_dir) / 'report.html'
        html_path.write_text(render_html(summary, pngs), encoding='utf-8')
    written = []
    if options.figures_dir:
        folder = pathlib.Path(options.figures_dir)
        folder.mkdir(parents=True, exist_ok=True)
        stem = pathlib.Path(summary['source'].rstrip('/')).stem
        for name, png in pngs.items():
            path = folder / f'{stem}_{name}.png'
            path.write_bytes(png)
            written.append(path)
    return html_path, tuple(written)
