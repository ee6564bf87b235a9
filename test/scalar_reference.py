"""A plain, per-posture Python transcription of spec sections 2-4, independent of the package.

Written straight from ``shared/spec/ergonomics.md`` with if/else chains, so that the vectorized
scorer can be checked against it on random postures. Tables come from the spec's JSON.
"""
import json
import pathlib

SPEC = pathlib.Path(__file__).resolve().parents[1].parent / 'shared' / 'spec'
TABLES = json.loads((SPEC / 'tables.json').read_text())


def _clamp(value, low, high):
    return max(low, min(high, value))


def rula_force(load, mode, shock, rule):
    """RULA force/load score of one group."""
    if shock:
        return 3
    if load < 2:
        return 0
    if load <= 10:
        return 1 if mode == 'intermittent' else 2
    if rule == 'paper':
        return 2 if mode == 'intermittent' else 3
    return 3


def upper_arm_base(a):
    """Upper arm band of RULA and REBA."""
    if -20 <= a <= 20:
        return 1
    if a < -20 or a <= 45:
        return 2
    if a <= 90:
        return 3
    return 4


def rula_one_side(x, task, th):
    """Score one side; ``x`` maps canonical joint names (this side's, unprefixed) to degrees."""
    ua = upper_arm_base(x['shoulder_flexion'])
    ua += task['shoulder_raised'] + (x['shoulder_abduction'] > th['abduction_deg'])
    ua -= task['arm_supported']
    ua = _clamp(ua, 1, 6)
    la = 1 if 60 <= x['elbow_flexion'] <= 100 else 2
    la = _clamp(la + (abs(x['shoulder_rotation']) > th['arm_rotation_deg']), 1, 3)
    w = abs(x['wrist_flexion'])
    wr = 1 if w <= th['wrist_neutral_deg'] else (2 if w <= 15 else 3)
    wr = _clamp(wr + (abs(x['wrist_deviation']) > th['wrist_deviation_deg']), 1, 4)
    tw = 2 if abs(x['forearm_pronation']) > th['wrist_twist_deg'] else 1
    a = TABLES['RULA_TABLE_A'][ua - 1][la - 1][wr - 1][tw - 1]
    muscle = int(task['muscle_use'])
    force = rula_force(task['load_kg'], task['load_mode'], task['shock'], task['force_rule'])
    c = a + muscle + force
    n = x['neck_flexion']
    if n < -th['neck_extension_deg']:
        nk = 4
    elif n <= 10:
        nk = 1
    elif n <= 20:
        nk = 2
    else:
        nk = 3
    nk += (abs(x['neck_rotation']) > th['neck_twist_deg'])
    nk += (abs(x['neck_lateral_bend']) > th['neck_side_bend_deg'])
    nk = _clamp(nk, 1, 6)
    t = x['trunk_flexion']
    if task['trunk_supported'] or abs(t) <= th['trunk_upright_deg']:
        tr = 1
    elif t <= 20:
        tr = 2
    elif t <= 60:
        tr = 3
    else:
        tr = 4
    tr += (abs(x['trunk_rotation']) > th['trunk_twist_deg'])
    tr += (abs(x['trunk_lateral_bend']) > th['trunk_side_bend_deg'])
    tr = _clamp(tr, 1, 6)
    legs = 1 if task['legs_supported'] else 2
    b = TABLES['RULA_TABLE_B'][nk - 1][tr - 1][legs - 1]
    d = b + muscle + force
    return TABLES['RULA_TABLE_C'][min(c, 8) - 1][min(d, 7) - 1]


def reba_one_side(x, knee, task, th):
    """Score one side's REBA; ``knee`` is the larger knee flexion."""
    n = x['neck_flexion']
    nk = 2 if (n > 20 or n < -th['neck_extension_deg']) else 1
    if (abs(x['neck_rotation']) > th['neck_twist_deg']
            or abs(x['neck_lateral_bend']) > th['neck_side_bend_deg']):
        nk += 1
    nk = _clamp(nk, 1, 3)
    t = x['trunk_flexion']
    if abs(t) <= th['trunk_upright_deg']:
        tr = 1
    elif abs(t) <= 20:
        tr = 2
    elif t <= 60:
        tr = 3
    else:
        tr = 4
    if (abs(x['trunk_rotation']) > th['trunk_twist_deg']
            or abs(x['trunk_lateral_bend']) > th['trunk_side_bend_deg']):
        tr += 1
    tr = _clamp(tr, 1, 5)
    legs = 2 if task['legs'] == 'unilateral' else 1
    if task['legs'] != 'sitting':
        if 30 <= knee <= 60:
            legs += 1
        elif knee > 60:
            legs += 2
    legs = _clamp(legs, 1, 4)
    load = task['load_kg']
    ls = (0 if load < 5 else (1 if load <= 10 else 2)) + int(task['shock'])
    score_a = TABLES['REBA_TABLE_A'][tr - 1][nk - 1][legs - 1] + ls
    ua = upper_arm_base(x['shoulder_flexion'])
    if (x['shoulder_abduction'] > th['abduction_deg']
            or abs(x['shoulder_rotation']) > th['arm_rotation_deg']):
        ua += 1
    ua = _clamp(ua + task['shoulder_raised'] - task['arm_supported'], 1, 6)
    la = 1 if 60 <= x['elbow_flexion'] <= 100 else 2
    wr = 1 if abs(x['wrist_flexion']) <= 15 else 2
    if (abs(x['wrist_deviation']) > th['wrist_deviation_deg']
            or abs(x['forearm_pronation']) > th['wrist_twist_deg']):
        wr += 1
    wr = _clamp(wr, 1, 3)
    score_b = TABLES['REBA_TABLE_B'][ua - 1][la - 1][wr - 1] + task['coupling']
    c = TABLES['REBA_TABLE_C'][score_a - 1][score_b - 1]
    return c + task['activity_static'] + task['activity_repeated'] + task['activity_rapid']


def side_view(posture, side):
    """Return this side's joints unprefixed, plus the axial joints."""
    view = {k: v for k, v in posture.items() if not k.startswith(('right_', 'left_'))}
    view.update({k[len(side) + 1:]: v for k, v in posture.items() if k.startswith(side + '_')})
    return view


def score_posture(posture, task, th):
    """Return (rula_right, rula_left, reba_right, reba_left) of one posture dict."""
    # Plain floats and bools: numpy bools would add as logical OR.
    posture = {name: float(value) for name, value in posture.items()}
    task = {name: (value.item() if hasattr(value, 'item') else value)
            for name, value in task.items()}
    knee = max(posture['right_knee_flexion'], posture['left_knee_flexion'])
    return (rula_one_side(side_view(posture, 'right'), task, th),
            rula_one_side(side_view(posture, 'left'), task, th),
            reba_one_side(side_view(posture, 'right'), knee, task, th),
            reba_one_side(side_view(posture, 'left'), knee, task, th))
