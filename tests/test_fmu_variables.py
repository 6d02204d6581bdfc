"""The FMU's variable table (twospeed.core.fmu_variables) against the compiled communication step it describes."""

from __future__ import annotations

import numpy as np
import pytest

from twospeed import Parameters
from twospeed.core import drive as D
from twospeed.core import fmu_variables as V
from twospeed.core.statistics import summarize
from twospeed.model.dofs import TH1, TH4, W1, W4
from twospeed.model.equations import pack, static_state


@pytest.fixture(scope="module")
def stepped() -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float]:
    """(window, end state, statistics, steps, step s) of 400 RK4 steps at a speed with contact loss."""
    p = Parameters(torque_drive_Nm=300.0)
    v = pack(p)
    x = static_state(p, p.torque_drive_Nm)
    x[W1:] = D.rigid_speeds(v, 1.45 * p.derived.omega_n_rad_s / p.teeth_1)
    x[W1] += 5.0  # a vibration to record
    window = np.full(D.C_SIZE, np.nan)
    buffers = D.drive_buffers()
    n, h = 400, 2e-6
    assert D.communication_step(x, np.array([p.torque_drive_Nm, p.derived.torque_load_Nm]), window,
                                D.drive_model(v), buffers, h, n) == 0
    return window, x, D.DriveBuffers(*buffers).statistics, n, h


def test_each_statistic_output_holds_its_field_of_the_step_summary(stepped):
    window, _, statistics, _, _ = stepped
    summary = summarize(statistics)._asdict()
    outputs = [o for o in V.OUTPUTS if o.statistic is not None]
    assert len(outputs) == len(V.WINDOW_STATISTICS) == 15
    for o in outputs:
        assert window[o.slot] == summary[o.statistic], o.name
    assert len({summary[o.statistic] for o in outputs}) > 8  # distinct values: a swapped slot would show


def test_speeds_angles_count_and_flags_sit_in_their_declared_slots(stepped):
    window, x, _, n, h = stepped
    by_name = {o.name: o for o in V.OUTPUTS}
    expected = {"omega_1_rad_s": x[W1], "omega_4_rad_s": x[W4], "theta_1_rad": x[TH1], "theta_4_rad": x[TH4],
                "internal_steps": n, "internal_step_size_s": h}
    for name, value in expected.items():
        assert window[by_name[name].slot] == value, name
    for o in V.OUTPUTS:
        assert np.isfinite(window[o.slot]), o.name
        if o.kind is bool:
            assert window[o.slot] in (0.0, 1.0), o.name


def test_the_real_outputs_are_the_head_of_the_window_and_every_slot_has_one_output():
    assert [o.slot for o in V.REAL_OUTPUTS] == list(range(len(V.REAL_OUTPUTS)))
    assert sorted(o.slot for o in V.OUTPUTS) == list(range(D.C_SIZE))
    assert all(o.unit for o in V.REAL_OUTPUTS) and not any(o.unit for o in V.OUTPUTS if o.kind is not float)


def test_an_undeclared_output_name_is_refused_by_name():
    assert V.output_names("omega_1_rad_s", "internal_steps") == ("omega_1_rad_s", "internal_steps")
    with pytest.raises(ValueError, match=r"not an output of the transmission FMU: omega_2_rad_s; allowed: .*"
                                         r"omega_1_rad_s"):
        V.output_names("omega_1_rad_s", "omega_2_rad_s")
