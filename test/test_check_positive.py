"""The one check of positive settings: what it accepts and how it names what it refuses."""
import numpy as np
import pytest

from dula_deba_ros.exceptions import check_positive, ConfigError


@pytest.mark.parametrize('value', [0.5, 3, np.float32(2.0), np.int64(7)])
def test_finite_positive_numbers_come_back_as_floats(value):
    out = check_positive('rate_hz', value)
    assert out == float(value) and type(out) is float


@pytest.mark.parametrize('value', [0, -1.0, float('nan'), float('inf'), True, '5', None,
                                   np.array([1.0])])
def test_anything_else_is_refused_with_the_setting_and_the_value(value):
    with pytest.raises(ConfigError, match=r'^rate_hz must be a finite number > 0, got '):
        check_positive('rate_hz', value)
