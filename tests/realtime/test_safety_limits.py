"""The supervisor's limits come from the crane and may only tighten it."""

import pytest

from cranectl.control import PID
from cranectl.control.config import LimitsConfig
from cranectl.plant import preset
from cranectl.realtime import RealTimeLoop, SafetyLimits, SimRig
from cranectl.reference import Circle


def test_the_supervisor_takes_the_cranes_limits_and_refuses_wider_ones():
    inteco = preset("inteco")
    lim = SafetyLimits.for_params(inteco)
    assert lim.force_max == inteco.limits.u_max and lim.travel_y == inteco.limits.y
    assert SafetyLimits.for_params(inteco, force_max=(20.0, 20.0, 34.0)).force_max[0] == 20.0
    with pytest.raises(ValueError, match=r"force_max\[1\] = 40 N is beyond the drive"):
        SafetyLimits.for_params(inteco, force_max=(34.0, 40.0, 34.0))
    with pytest.raises(ValueError, match="travel_x"):
        SafetyLimits.for_params(inteco, travel_x=(-0.5, 0.36))
    # the defaults are the chapter's rig, read from the plant's limits, not restated
    assert SafetyLimits() == SafetyLimits.for_params(preset("chapter"))


def test_a_loop_refuses_safety_limits_wider_than_its_crane():
    inteco = preset("inteco")
    ref = Circle(R_d=0.4)
    with pytest.raises(ValueError, match="beyond the drive of crane 'inteco'"):
        RealTimeLoop(SimRig(inteco), PID(ts=0.01), ref, 0.01, 1.0, params=inteco,
                     limits=SafetyLimits(), force_rig=True)


def test_a_config_made_from_a_crane_takes_its_speeds():
    big = preset("industrial")
    assert LimitsConfig.of_crane(big).v_max == big.limits.v_max
    assert LimitsConfig.of_crane(big).u_max == big.limits.u_max
