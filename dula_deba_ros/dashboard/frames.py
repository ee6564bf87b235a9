"""What a dashboard frame holds, from the plain contents of the topics; no ROS, no scoring.

Every function takes what a message carries (names, numbers, key-value strings) and returns
JSON-able values; the ``ergonomics_dashboard`` node copies the messages' fields in. The
frame's keys (see docs/dashboard.md):

``stamp_ns``: header stamp of the assessed joint state; ``scores``: per method the shown score
(the monitor's own string), its band (RULA/DULA action level 1..4, REBA/DEBA risk level 0..4),
the band's words, the side and a ``risk`` 0..3 (green, yellow, orange, red) for the colour;
``skeleton``/``ghost``: segments ``[x0, y0, z0, x1, y1, z1, '#rrggbb', alpha]`` (world frame,
m) and the text; ``top_joints``: the three joints whose change lowers the surrogate most;
``suggested``: the latest optimal posture's biggest changes; ``teleop``: the cell's state.
"""
import math
from typing import Optional, Sequence

# Band -> risk colour index (0 green, 1 yellow, 2 orange, 3 red).
_RULA_RISK = {1: 0, 2: 1, 3: 2, 4: 3}
_REBA_RISK = {0: 0, 1: 0, 2: 1, 3: 2, 4: 3}
METHODS = ('rula', 'reba', 'dula', 'deba')


def scores_of(statuses: Sequence[tuple]) -> tuple:
    """The methods' scores from the monitor's assessment statuses.

    Args:
        statuses: ``(name, level, message, {key: value})`` per status, e.g.
            ``('ergonomics: rula', 1, 'RULA 4 ...', {'score': '4', 'action_level': '2', ...})``.

    Returns:
        ``(scores, error)``: method to ``{'score', 'band', 'band_text', 'side', 'risk',
        'level'}`` for the scored methods; and the input status's message where the monitor
        rejected the joint state (None otherwise).
    """
    scores, error = {}, None
    for name, level, message, values in statuses:
        method = name.split(': ', 1)[-1]
        if method == 'input':
            if level >= 2:
                error = message
            continue
        if method not in METHODS or 'score' not in values:
            continue
        key = 'action_level' if method in ('rula', 'dula') else 'risk_level'
        try:
            band = int(values[key])
        except (KeyError, ValueError):
            continue
        risk = (_RULA_RISK if key == 'action_level' else _REBA_RISK).get(band, 3)
        scores[method] = {'score': values['score'], 'band': band,
                          'band_text': values.get(key.split('_')[0], ''),
                          'side': values.get('side', ''), 'risk': risk, 'level': int(level)}
    return scores, error


def top_joints(names: Sequence[str], position_rad: Sequence[float],
               gradient: Sequence[float]) -> list:
    """The three joints to change first: largest gradient magnitude, moved against it.

    Args:
        names: Joint names.
        position_rad: The posture, radians.
        gradient: d(score)/d(angle), score per radian.

    Returns:
        ``{'joint', 'gradient', 'direction', 'angle_deg'}`` per joint, largest first;
        ``direction`` is ``'decrease'`` where the gradient is positive (lowering the angle
        lowers the score), ``'increase'`` where negative. Zero and non-finite gradients are
        left out.
    """
    rows = [(abs(g), n, p, g) for n, p, g in zip(names, position_rad, gradient)
            if math.isfinite(g) and g != 0.0]
    rows.sort(key=lambda row: -row[0])
    return [{'joint': n, 'gradient': round(g, 4),
             'direction': 'decrease' if g > 0 else 'increase',
             'angle_deg': round(math.degrees(p), 1)} for _, n, p, g in rows[:3]]


def segments_of(points: Sequence[tuple], colors: Sequence[tuple]) -> list:
    """LINE_LIST points and colours as segments ``[x0, y0, z0, x1, y1, z1, '#rrggbb', a]``.

    Args:
        points: ``(x, y, z)`` per point, two per segment, m.
        colors: ``(r, g, b, a)`` per point (0..1), or empty for one grey.
    """
    out = []
    for i in range(0, len(points) - 1, 2):
        r, g, b, a = colors[i] if i < len(colors) else (0.6, 0.6, 0.6, 1.0)
        hex_color = '#' + ''.join(f'{min(max(int(round(v * 255)), 0), 255):02x}'
                                  for v in (r, g, b))
        out.append([round(float(v), 4) for v in (*points[i], *points[i + 1])]
                   + [hex_color, round(float(a), 3)])
    return out


def suggestion_of(names: Sequence[str], suggested_rad: Sequence[float],
                  current: Optional[dict], stamp_ns: int) -> dict:
    """The suggested posture's five biggest changes from the current posture.

    Args:
        names: Joint names of the suggestion.
        suggested_rad: Its angles, radians.
        current: Joint name to the current angle (radians), or None when unknown.
        stamp_ns: Stamp of the posture the suggestion started from.

    Returns:
        ``{'stamp_ns', 'joints': [{'joint', 'suggested_deg', 'now_deg', 'change_deg'}]}``;
        without a current posture the joints farthest from 0 are listed.
    """
    current = current or {}
    rows = [(abs(value - current.get(name, 0.0)), name, value, current.get(name))
            for name, value in zip(names, suggested_rad)]
    rows.sort(key=lambda row: -row[0])
    return {'stamp_ns': int(stamp_ns), 'joints': [
        {'joint': n, 'suggested_deg': round(math.degrees(v), 1),
         'now_deg': None if c is None else round(math.degrees(c), 1),
         'change_deg': None if c is None else round(math.degrees(v - c), 1)}
        for _, n, v, c in rows[:5]]}
