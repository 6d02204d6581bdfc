"""The calls that differ between checkouts, for the benchmark scripts that run another commit's library.

:data:`SHIM` is Python source that a subprocess script runs first, with the
library under comparison on sys.path: it imports the library's modules by
their names in either layout (the layered packages of today, the flat modules
of 414d090 and older) and defines the kernel calls the scripts time or compare
in either kernel interface (the grouped arguments of today, the positional
lists of 414d090). Everything after it uses these names only.
"""

from __future__ import annotations

__all__ = ["SHIM"]

SHIM = r'''
import importlib
import numpy as np

def _module(name, before_layers):  # before_layers: the name in a checkout of the flat layout (414d090, older)
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError:
        return importlib.import_module(before_layers)

K = _module("twospeed.core.kernels", "twospeed._kernels")
D = _module("twospeed.core.drive", "twospeed._drive")
eq = _module("twospeed.model.equations", "twospeed.equations")
metrics = _module("twospeed.core.metrics", "twospeed.metrics")
P_TD, P_TL, pack, static_state = eq.P_TD, eq.P_TL, eq.pack, eq.static_state
new_statistics, point_metrics = metrics.new_statistics, metrics.point_metrics
GROUPED = hasattr(K, "Steps")  # the kernels take grouped arguments (Steps, ExcitationTable, DriveModel)
excitation_table = (_module("twospeed.core.excitation", "twospeed._kernels") if GROUPED else K).excitation_table


def integrate_point(x, v, table, first_step, h, omega_m1, omega_m2, n_skip, n_record, stats):
    """The sweep kernel: n_skip + n_record RK4 steps of h (s) at constant speed, the last n_record into stats."""
    if GROUPED:
        return K.integrate_point(x, v, K.ExcitationTable(table, first_step, omega_m1, omega_m2),
                                 steps=K.Steps(h, n_skip, n_record), statistics=stats)
    return K.integrate_point(x, table, first_step, h, omega_m1, omega_m2, n_skip, n_record, v[P_TD], v[P_TL], v,
                             stats)


def fmu_stepper(v, torques):
    """(step, window): step(x, h, n) is the FMU's compiled communication step of n RK4 steps of h (s) at the
    torques (an array, N m), its parameters and buffers kept; it writes every output into window."""
    window = np.zeros(D.C_SIZE)
    if GROUPED:
        model, buffers = D.drive_model(v), D.drive_buffers()
        return (lambda x, h, n: D.communication_step(x, torques, window, model, buffers, h, n)), window
    backup, acc, out = np.zeros(D.BACKUP_SIZE), np.zeros(D.S_SIZE), np.zeros(D.O_SIZE)
    mesh, weights, general = D.mesh_array(v), D.mean_speed_weights(v), D.clutch_specialization(v)
    return (lambda x, h, n: D.communication_step(x, backup, h, n, torques, v, mesh, acc, out, weights, window,
                                                 general)), window


def advance(x, v, torque_drive, torque_load, h, n):
    """The FMU's kernel for tests and benchmarks: n RK4 steps of h (s) at the torques (N m)."""
    if GROUPED:
        return D.advance(x, v, (torque_drive, torque_load), h_s=h, n_steps=n, statistics=np.zeros(D.S_SIZE),
                         instant=np.zeros(D.O_SIZE))
    return D.advance(x, h, n, torque_drive, torque_load, v, np.zeros(D.S_SIZE), np.zeros(D.O_SIZE))
'''
