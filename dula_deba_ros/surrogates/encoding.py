"""Inputs and labels of DULA and DEBA (spec section 6), numpy only.

DULA sees one side: the 10 upper-body joints (3 trunk + 7 arm), the neck angles and the RULA
task parameters; its label is that side's RULA grand score 1..7. DEBA sees the same 10 joints,
the REBA knee angle (the larger knee flexion), the neck angles and the REBA task parameters; its
label is that side's REBA Score C 1..12 (the activity score is added afterwards, as in the
paper). The left side is encoded by mirroring the posture, so one network serves both sides.

RULA group-B muscle/force overrides (``muscle_use_b`` etc.) are not surrogate inputs: DULA
assumes group B equals group A, as the paper does.
"""
import numpy as np

from dula_deba_ros.ergonomics.inputs import ErgonomicInputs
from dula_deba_ros.ergonomics.joints import JOINT_INDEX, SIDES
from dula_deba_ros.ergonomics.reba import reba_side
from dula_deba_ros.ergonomics.rula import rula_side
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import ConfigError

KINDS = ('dula', 'deba')
# The networks' labels: RULA grand score (DULA), REBA Score C (DEBA).
SCORE_RANGE = {'dula': (1, 7), 'deba': (1, 12)}
# The reported values: DEBA's is Score C plus the activity score (0..3), REBA's 1..15.
VALUE_RANGE = {'dula': (1, 7), 'deba': (1, 15)}
# The surrogates' input domain, deg: twice a full turn, beyond every range of motion and every
# band edge (where each soft step is saturated). A finite angle beyond it (1e300 rad) would
# overflow float32 on its way into a network (inf, then NaN); it is clipped to the edge first.
INPUT_LIMIT_DEG = 720.0
_INPUT_LIMIT_RAD = float(np.deg2rad(INPUT_LIMIT_DEG))

_TRUNK = ('trunk_flexion', 'trunk_lateral_bend', 'trunk_rotation')
_ARM = ('shoulder_flexion', 'shoulder_abduction', 'shoulder_rotation', 'elbow_flexion',
        'forearm_pronation', 'wrist_flexion', 'wrist_deviation')
_NECK = ('neck_flexion', 'neck_lateral_bend', 'neck_rotation')

# Joint features of the right side, in input order; the left side mirrors onto them.
JOINT_FEATURES = {
    'dula': _TRUNK + tuple(f'right_{j}' for j in _ARM) + _NECK,
    'deba': _TRUNK + tuple(f'right_{j}' for j in _ARM) + ('knee_flexion',) + _NECK,
}
TASK_FEATURES = {
    'dula': ('shoulder_raised', 'arm_supported', 'legs_supported', 'trunk_supported',
             'muscle_use', 'load_kg', 'load_static', 'load_repeated', 'shock', 'paper_rule'),
    'deba': ('shoulder_raised', 'arm_supported', 'load_kg', 'shock', 'legs_unilateral',
             'legs_sitting', 'coupling'),
}
FEATURES = {kind: JOINT_FEATURES[kind] + TASK_FEATURES[kind] for kind in KINDS}


def check_kind(kind: str) -> str:
    """Return ``kind`` if it is ``'dula'`` or ``'deba'``, else raise ConfigError."""
    if kind not in KINDS:
        raise ConfigError(f'unknown surrogate kind {kind!r}; expected one of {KINDS}')
    return kind


def check_side(side: str) -> str:
    """Return ``side`` if it is ``'right'`` or ``'left'``, else raise ConfigError."""
    if side not in SIDES:
        raise ConfigError(f'unknown side {side!r}; expected one of {SIDES}')
    return side


def clip_to_domain(angles_rad) -> np.ndarray:
    """Clip postures to the surrogates' input domain (:data:`INPUT_LIMIT_DEG`), float64.

    Args:
        angles_rad: Postures, shape (..., 22), radians.

    Returns:
        The postures, same shape, radians, each angle within +-INPUT_LIMIT_DEG (NaN kept).
    """
    return np.clip(np.asarray(angles_rad, dtype=float), -_INPUT_LIMIT_RAD, _INPUT_LIMIT_RAD)


def joint_columns(kind: str) -> np.ndarray:
    """Canonical joint index of each right-side joint feature (see ``side_encoder``)."""
    return np.array([JOINT_INDEX['right_knee_flexion' if name == 'knee_flexion' else name]
                     for name in JOINT_FEATURES[check_kind(kind)]])


def task_features(kind: str, task: TaskParameters, shape: tuple) -> np.ndarray:
    """Encode the task parameters, shape ``shape + (len(TASK_FEATURES[kind]),)``, float32."""
    codes = task.encoded
    if check_kind(kind) == 'dula':
        mode = codes['load_mode_code']
        columns = [task.shoulder_raised, task.arm_supported, task.legs_supported,
                   task.trunk_supported, task.muscle_use, task.load_kg, mode == 1, mode == 2,
                   task.shock, codes['paper_force_rule']]
    else:
        legs = codes['legs_code']
        columns = [task.shoulder_raised, task.arm_supported, task.load_kg, task.shock,
                   legs == 3, legs == 2, task.coupling]
    return np.stack([np.broadcast_to(np.asarray(c, dtype=np.float32), shape) for c in columns],
                    axis=-1)


def encode(kind: str, angles_deg: np.ndarray, task: TaskParameters = TaskParameters(),
           side: str = 'right') -> np.ndarray:
    """Encode postures and task parameters as surrogate inputs.

    Args:
        kind: ``'dula'`` or ``'deba'``.
        angles_deg: Postures, shape (..., 22), degrees.
        task: Task parameters, broadcasting against shape (...).
        side: The side to score; the left side is mirrored onto the right.

    Returns:
        Inputs, shape (..., len(FEATURES[kind])), float32, degrees and kg unscaled (the network
        scales its inputs itself).
    """
    # The encoder imports this module's feature names, hence the late import.
    from dula_deba_ros.surrogates.side_encoder import side_encoder
    angles_deg = np.asarray(angles_deg, dtype=float)
    shape = np.broadcast_shapes(angles_deg.shape[:-1], *(np.shape(v) for v in (
        task.load_kg, task.shock, task.coupling)))
    return side_encoder(check_kind(kind)).encode(angles_deg, side,
                                                 task_features(kind, task, shape))


def activity(kind: str, task: TaskParameters) -> np.ndarray:
    """What is added to the network's value: REBA's activity score (DEBA), 0 (DULA), float32.

    Returns:
        0 or the sum of the three activity flags, broadcasting like the task, float32.
    """
    if check_kind(kind) == 'dula':
        return np.float32(0.0)
    return (np.asarray(task.activity_static, dtype=np.float32)
            + np.asarray(task.activity_repeated, dtype=np.float32)
            + np.asarray(task.activity_rapid, dtype=np.float32))


def labels(kind: str, angles_deg: np.ndarray, task: TaskParameters = TaskParameters(),
           side: str = 'right', thresholds: Thresholds = Thresholds()) -> np.ndarray:
    """Exact labels: RULA grand score (DULA) or REBA Score C (DEBA) of one side, int8 (...)."""
    inputs = ErgonomicInputs.from_angles(angles_deg, side, thresholds)
    if check_kind(kind) == 'dula':
        return rula_side(inputs, task, thresholds).score
    return reba_side(inputs, task, thresholds).table_c


def band_edges(kind: str, thresholds: Thresholds = Thresholds()) -> list:
    """Where the exact score can change, per input feature: ``(feature, edge, scale)``.

    Edges of magnitude rules (``abs(x) > T``) appear at ``+T`` and ``-T``. ``scale`` is the
    feature's unit of softness: 1 for degrees, 0.1 for kg.

    Returns:
        List of (feature index, edge value, scale).
    """
    t = thresholds
    edges = {
        'trunk_flexion': (-20.0, -t.trunk_upright_deg, t.trunk_upright_deg, 20.0, 60.0),
        'trunk_lateral_bend': (-t.trunk_side_bend_deg, t.trunk_side_bend_deg),
        'trunk_rotation': (-t.trunk_twist_deg, t.trunk_twist_deg),
        'right_shoulder_flexion': (-20.0, 20.0, 45.0, 90.0),
        'right_shoulder_abduction': (t.abduction_deg,),
        'right_shoulder_rotation': (-t.arm_rotation_deg, t.arm_rotation_deg),
        'right_elbow_flexion': (60.0, 100.0),
        'right_forearm_pronation': (-t.wrist_twist_deg, t.wrist_twist_deg),
        'right_wrist_flexion': (-15.0, -t.wrist_neutral_deg, t.wrist_neutral_deg, 15.0),
        'right_wrist_deviation': (-t.wrist_deviation_deg, t.wrist_deviation_deg),
        'knee_flexion': (30.0, 60.0),
        'neck_flexion': (-t.neck_extension_deg, 10.0, 20.0),
        'neck_lateral_bend': (-t.neck_side_bend_deg, t.neck_side_bend_deg),
        'neck_rotation': (-t.neck_twist_deg, t.neck_twist_deg),
        'load_kg': (2.0, 5.0, 10.0),
    }
    if kind == 'dula':
        edges['trunk_flexion'] = edges['trunk_flexion'][1:]
    else:
        edges['right_wrist_flexion'] = (-15.0, 15.0)
        edges['neck_flexion'] = (-t.neck_extension_deg, 20.0)
        edges['load_kg'] = (5.0, 10.0)
    # Which band an edge value itself belongs to: RULA/REBA edges belong to the lower band
    # ("> 20"), except the knee's "30 <= k" and the loads' "2 <= load", "5 <= load". The edge
    # is moved a hundredth of a unit into the band it does not hold, so that inputs exactly on
    # an edge (whole degrees, whole kg) fall on the right side of the soft step.
    upper_holds = {('knee_flexion', 30.0), ('load_kg', 2.0), ('load_kg', 5.0)}
    out = []
    for index, name in enumerate(FEATURES[check_kind(kind)]):
        scale = 0.1 if name == 'load_kg' else 1.0
        for edge in edges.get(name, ()):
            outward = 1.0 if edge > 0 or name == 'load_kg' else -1.0
            if (name, edge) in upper_holds:
                outward = -outward
            out.append((index, float(edge) + 0.01 * scale * outward, scale))
    return out
