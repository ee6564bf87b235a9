"""Built-in sample of named work postures with their task parameters, for the demo.

Angles are canonical joint angles in degrees (spec section 1); a joint a posture does not name
is 0 (anatomical neutral). The angles are typical values of each task, chosen to span the
RULA action levels and REBA risk levels, not measurements.
"""
from dataclasses import dataclass, field, fields
from typing import Mapping

import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, posture_from_mapping, SIDES
from dula_deba_ros.ergonomics.task import FIELD_NAMES, TaskParameters


def _both(**angles_deg: float) -> dict:
    """Return the given sided angles (e.g. ``elbow_flexion=90``) for both sides."""
    return {f'{side}_{name}': value for side in SIDES for name, value in angles_deg.items()}


def _right(**angles_deg: float) -> dict:
    return {f'right_{name}': value for name, value in angles_deg.items()}


@dataclass(frozen=True)
class SamplePosture:
    """One named posture of the sample.

    Attributes:
        name: Identifier, snake_case.
        description: What the person is doing.
        angles_deg: Canonical joint name to angle, degrees; joints not named are 0.
        task: Task parameters (``TaskParameters`` field names); those not named take defaults.
    """

    name: str
    description: str
    angles_deg: Mapping[str, float]
    task: Mapping[str, object] = field(default_factory=dict)


SAMPLE_POSTURES = (
    SamplePosture('standing_neutral', 'standing upright, arms hanging, elbows slightly bent',
                  _both(elbow_flexion=10.0)),
    SamplePosture('workbench_good', 'standing at a well-set workbench, forearms level',
                  {'neck_flexion': 10.0, **_both(shoulder_flexion=15.0, elbow_flexion=85.0)}),
    SamplePosture('seated_typing', 'typing on a keyboard, seated with back support',
                  {'neck_flexion': 15.0,
                   **_both(shoulder_flexion=15.0, shoulder_abduction=15.0,
                           elbow_flexion=95.0, forearm_pronation=75.0, wrist_flexion=-20.0,
                           wrist_deviation=15.0, knee_flexion=90.0)},
                  {'legs': 'sitting', 'trunk_supported': True, 'muscle_use': True,
                   'activity_repeated': True}),
    SamplePosture('phone_reading', 'standing, reading a phone held at chest height',
                  {'neck_flexion': 45.0,
                   **_both(shoulder_flexion=20.0, elbow_flexion=110.0, wrist_flexion=25.0)},
                  {'activity_static': True, 'muscle_use': True}),
    SamplePosture('overhead_drilling', 'drilling into a ceiling, arms raised, head back',
                  {'neck_flexion': -35.0,
                   **_both(shoulder_flexion=150.0, shoulder_abduction=40.0, elbow_flexion=40.0,
                           wrist_flexion=-20.0)},
                  {'shoulder_raised': True, 'load_kg': 3.0, 'load_mode': 'static',
                   'muscle_use': True, 'activity_static': True, 'coupling': 1}),
    SamplePosture('lifting_from_floor', 'stoop lift of a box from the floor, legs nearly straight',
                  {'trunk_flexion': 80.0, 'neck_flexion': 25.0,
                   **_both(shoulder_flexion=75.0, elbow_flexion=10.0, knee_flexion=20.0)},
                  {'load_kg': 15.0, 'coupling': 1, 'activity_rapid': True}),
    SamplePosture('squat_lift', 'squat lift of a box, back kept straighter',
                  {'trunk_flexion': 35.0, 'neck_flexion': 10.0,
                   **_both(shoulder_flexion=35.0, elbow_flexion=25.0, knee_flexion=110.0)},
                  {'load_kg': 12.0, 'legs_supported': False, 'coupling': 1}),
    SamplePosture('reaching_across', 'seated, right hand reaching across the desk to the left',
                  {'trunk_flexion': 20.0, 'trunk_rotation': 25.0, 'trunk_lateral_bend': 12.0,
                   'neck_rotation': 20.0, 'left_elbow_flexion': 80.0,
                   'left_knee_flexion': 90.0, 'right_knee_flexion': 90.0,
                   **_right(shoulder_flexion=80.0, shoulder_abduction=20.0,
                            shoulder_rotation=55.0, elbow_flexion=20.0, wrist_deviation=12.0)},
                  {'legs': 'sitting', 'load_kg': 1.0}),
    SamplePosture('kneeling_floor_work', 'kneeling, laying floor tiles',
                  {'trunk_flexion': 50.0, 'neck_flexion': 30.0, 'neck_rotation': 15.0,
                   **_both(shoulder_flexion=55.0, elbow_flexion=60.0, wrist_flexion=-30.0,
                           knee_flexion=125.0)},
                  {'legs': 'unilateral', 'legs_supported': False, 'muscle_use': True,
                   'activity_static': True, 'activity_repeated': True}),
    SamplePosture('carrying_box', 'walking with a 10 kg box held at the waist',
                  _both(shoulder_flexion=30.0, elbow_flexion=90.0, forearm_pronation=-30.0),
                  {'legs': 'walking', 'load_kg': 10.0, 'load_mode': 'static', 'coupling': 1}),
    SamplePosture('assembly_line', 'standing, repetitive small-part assembly on a low belt',
                  {'trunk_flexion': 15.0, 'neck_flexion': 25.0,
                   **_both(shoulder_flexion=40.0, elbow_flexion=75.0, wrist_flexion=25.0,
                           wrist_deviation=15.0)},
                  {'muscle_use': True, 'load_kg': 1.0, 'load_mode': 'repeated',
                   'activity_repeated': True}),
    SamplePosture('screwdriving_sideways', 'driving a screw beside the body, arm out to the side',
                  {'trunk_lateral_bend': 20.0, 'neck_lateral_bend': 15.0,
                   'left_elbow_flexion': 10.0,
                   **_right(shoulder_flexion=30.0, shoulder_abduction=90.0, elbow_flexion=45.0,
                            forearm_pronation=-80.0, wrist_deviation=-15.0)},
                  {'load_kg': 4.0, 'load_mode': 'repeated', 'muscle_use': True,
                   'activity_repeated': True}),
    SamplePosture('microscope_work', 'seated at a microscope, forearms resting on the bench',
                  {'trunk_flexion': 20.0, 'neck_flexion': 30.0,
                   **_both(shoulder_flexion=35.0, elbow_flexion=100.0, wrist_flexion=10.0,
                           knee_flexion=90.0)},
                  {'legs': 'sitting', 'arm_supported': True, 'activity_static': True}),
)


def sample_angles_deg() -> np.ndarray:
    """Return the sample postures, shape (len(SAMPLE_POSTURES), 22), degrees."""
    return np.stack([posture_from_mapping(posture.angles_deg, neutral=CANONICAL_JOINTS)
                     for posture in SAMPLE_POSTURES])


def sample_records() -> list:
    """Return the sample as rows of a posture file: ``id``, 22 joints (deg), task columns.

    Task parameters that some posture sets are columns of every row, with the default of
    spec section 5 where a posture does not set them.
    """
    defaults = {f.name: f.default for f in fields(TaskParameters)}
    named = {name for posture in SAMPLE_POSTURES for name in posture.task}
    task_fields = [name for name in FIELD_NAMES if name in named]  # in TaskParameters order
    records = []
    for posture, angles in zip(SAMPLE_POSTURES, sample_angles_deg()):
        record = {'id': posture.name}
        record.update((name, float(value)) for name, value in zip(CANONICAL_JOINTS, angles))
        record.update((name, posture.task.get(name, defaults[name])) for name in task_fields)
        records.append(record)
    return records
