"""Joint columns of an input file: canonical joints, or the human model's joints.

A file names its joints by one of the two name sets (spec section 1), never a mix: the
canonical joints (degrees, or radians) or the joints of the example-robot-data ``human`` model
(radians, as in the model), mapped by :mod:`dula_deba_ros.kinematics.joint_names`.
"""
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX, NUM_JOINTS
from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.inputs.joint_state import CANONICAL_OF_HUMAN as _CANONICAL_OF_HUMAN
from dula_deba_ros.inputs.joint_state import check_neutral
from dula_deba_ros.kinematics.joint_names import (
    HUMAN_MODEL_JOINTS, human_to_canonical, UNMAPPED_HUMAN_JOINTS)

__all__ = ('check_neutral', 'JointColumns')

# Up to this many missing joint columns are an error each (naming the column); more are one
# error listing them (a header of another kind of file, or of another name set).
MISSING_LISTED_APART = 3


@dataclass(frozen=True)
class JointColumns:
    """Which columns of a file (or names of a JointState) hold joints, and how to map them.

    Attributes:
        columns: The joint columns, in file order; human model joints without a canonical
            joint among them (a bag's hips, say) are ignored.
        human: True if they are human model joints (radians), False if canonical.
        neutral: Canonical joints assumed 0 where the file has no column for them.
    """

    columns: tuple[str, ...]
    human: bool
    neutral: tuple[str, ...]

    @classmethod
    def classify(cls, names: Sequence[str], neutral: Sequence[str], source: str
                 ) -> tuple['JointColumns', list]:
        """Sort out the joint columns of a header.

        Args:
            names: Header names that are not ``id`` or task parameters.
            neutral: Joints (canonical or human model names) to assume 0 without a column.
            source: The file name, for errors.

        Returns:
            ``(joint_columns, errors)``: errors (InputFileError, row 0) for unknown joints,
            human model joints without a canonical joint, a mix of both name sets, and
            missing joints.
        """
        neutral = check_neutral(neutral)
        errors = []
        canonical = [n for n in names if n in JOINT_INDEX]
        human = [n for n in names if n in _CANONICAL_OF_HUMAN]
        for name in names:
            if name in UNMAPPED_HUMAN_JOINTS:
                errors.append(InputFileError(
                    source, 'human model joint without a canonical joint; RULA and REBA do '
                    'not use it, remove the column', row=0, column=name))
            elif name not in JOINT_INDEX and name not in _CANONICAL_OF_HUMAN:
                errors.append(InputFileError(
                    source, 'unknown joint (not a canonical joint, a human model joint, a task '
                    'parameter or id)', row=0, column=name))
        if canonical and human:
            errors.append(InputFileError(
                source, f'mixes canonical joints ({canonical[0]!r}, ...) and human model '
                f'joints ({human[0]!r}, ...); use one name set', row=0))
            return cls(tuple(canonical), False, neutral), errors
        is_human = bool(human)
        columns = tuple(human if is_human else canonical)
        expected = HUMAN_MODEL_JOINTS if is_human else CANONICAL_JOINTS
        missing = [name for name in expected if name not in columns
                   and (_CANONICAL_OF_HUMAN[name] if is_human else name) not in neutral]
        if len(missing) > MISSING_LISTED_APART:
            # A header of another kind of file: one error that lists them, not one per joint.
            errors.append(InputFileError(
                source, f'missing columns {", ".join(missing)} ({len(missing)} of the '
                f'{len(expected)} joints; or name them neutral to assume 0)', row=0))
        else:
            errors += [InputFileError(source, 'missing column (or name the joint neutral to '
                                      'assume 0)', row=0, column=name) for name in missing]
        return cls(columns, is_human, neutral), errors

    def to_canonical_deg(self, values: Mapping[str, np.ndarray], count: int, *,
                         radians: bool = False) -> np.ndarray:
        """Return canonical postures from the columns' values.

        Args:
            values: Column name to values, shape (count,), NaN where a cell is bad.
            count: Number of rows.
            radians: Canonical columns are radians (human model columns always are).

        Returns:
            Postures, shape (count, 22), degrees; NaN where a source cell is bad.
        """
        if self.human:
            # Only the neutral joints may lack their model joints, so this cannot fail.
            canonical_rad = human_to_canonical(
                {name: values[name] for name in self.columns}, neutral=self.neutral,
                strict=False)
            posture = np.stack([np.broadcast_to(canonical_rad[name], (count,))
                                for name in CANONICAL_JOINTS], axis=-1)
            return np.rad2deg(posture)
        posture = np.zeros((count, NUM_JOINTS))
        for name in self.columns:
            posture[:, JOINT_INDEX[name]] = values[name]
        return np.rad2deg(posture) if radians else posture

    def column_of(self, joint: str) -> str:
        """Return the column(s) a canonical joint comes from, joined by ``+``, for errors."""
        if not self.human:
            return joint
        sources = [n for n in self.columns if _CANONICAL_OF_HUMAN[n] == joint]
        return '+'.join(sources) or joint
