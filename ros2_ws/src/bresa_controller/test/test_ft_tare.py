"""The F/T tare: the mean of still readings, refused when the force moved."""

import numpy as np
import pytest

from bresa_controller.ft_tare import WrenchTare


def test_the_bias_is_the_mean_of_still_readings():
    rng = np.random.default_rng(0)
    offset = np.array([1.0, -2.0, 3.0, 0.01, -0.02, 0.0])
    tare = WrenchTare(100)
    done = [tare.add(offset + rng.normal(0.0, 0.05, 6)) for _ in range(100)]
    assert done == [False] * 99 + [True]
    bias, said = tare.result()
    np.testing.assert_allclose(bias, offset, atol=0.02)
    assert said.startswith("F/T bias force [") and said.endswith("over 100 readings")


def test_a_force_that_varies_is_refused():
    tare = WrenchTare(10, max_spread=2.0)
    for k in range(10):
        tare.add(np.array([0.0, 0.0, 3.0 * (-1) ** k, 0.0, 0.0, 0.0]))  # +-3 N: in contact, or moving
    bias, said = tare.result()
    assert bias is None and "varied by up to 3.00 N" in said


@pytest.mark.parametrize("samples, spread", [(0, 2.0), (10, 0.0)])
def test_bad_tare_settings_are_refused(samples, spread):
    with pytest.raises(ValueError):
        WrenchTare(samples, spread)
