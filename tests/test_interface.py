import numpy as np

from cmsweep.model.interface import Gains, element_output, motor_command, sensor_value
from cmsweep.config.presets import PRESETS


def test_equations_7_to_10():
    g = Gains(g_u=2.0, o_u=-1.0, g_uout=0.5, o_uout=0.25, g_sin=-2.0, o_sin=1.0, g_s=3.0, o_s=-0.5)
    u = np.array([0.0, 0.5, 1.0])
    np.testing.assert_allclose(element_output(u, g), [-1.0, 0.0, 1.0])
    np.testing.assert_allclose(motor_command(u, g), [-0.25, 0.25, 0.75])
    s_raw = np.array([0.0, 0.25, 2.0])   # s_in = 1, 0.5, -3
    np.testing.assert_allclose(sensor_value(s_raw, g, clamp_s_in=False), [2.5, 1.0, -9.5])
    # footnote 3: s_in clipped to [-1, 1] first
    np.testing.assert_allclose(sensor_value(s_raw, g, clamp_s_in=True), [2.5, 1.0, -3.5])


def test_paper_presets():
    f4 = PRESETS["fig4"]
    assert (f4.rule, f4.sensor, f4.a, f4.eps1, f4.eps2) == ("A", "tension", 1.55, 0.3, 0.3)
    assert (f4.gains.g_uout, f4.gains.o_uout, f4.gains.g_sin, f4.gains.o_sin) == (0.5, 0.5, -2.5, 3.0)
    assert (f4.gains.g_u, f4.gains.o_u, f4.gains.g_s, f4.gains.o_s) == (1.7, -0.65, 2.0, -1.0)
    f5 = PRESETS["fig5"]
    assert (f5.rule, f5.sensor, f5.gains.g_sin, f5.gains.o_sin, f5.gains.g_s, f5.gains.o_s) == ("B", "length", 1.0, 0.0, 1.0, 0.0)
    assert PRESETS["fig3"].eps1 == PRESETS["fig3"].eps2 == 0.0
