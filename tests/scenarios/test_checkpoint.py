"""The runner's checkpoint files: rows kept as they finish, resume data saved in place and read back."""

from __future__ import annotations

from pathlib import Path

from twospeed.cosim.driver import Checkpoint

COLUMNS = ("omega_h", "kv1")


def _row(i: int) -> dict[str, float]:
    return {"omega_h": 0.1 * i, "kv1": 1.0 + i / 3.0}


def test_rows_after_the_last_save_are_dropped_and_the_save_read_back(tmp_path: Path):
    with Checkpoint(tmp_path, "sweep_up", COLUMNS, save_interval_s=3600.0) as cp:
        cp.start()
        cp.append([_row(0)], 1, lambda: {"marker": "first"})  # within the interval: rows only
        cp.append([_row(1)], 2, lambda: {"marker": "second"}, last=True)  # forced save, 2 rows
        cp.append([_row(2)], 3, lambda: {"marker": "not saved"})  # an interruption would follow here
    assert len(cp.csv.read_text().splitlines()) == 1 + 3  # every finished row is on disk
    with Checkpoint(tmp_path, "sweep_up", COLUMNS) as again:
        rows, state = again.load()
    assert state is not None and state["marker"] == "second" and state["rows"] == 2
    assert rows == [{"omega_h": 0.1 * i, "kv1": float(f"{1.0 + i / 3.0:.12g}")} for i in range(2)]
    assert len(cp.csv.read_text().splitlines()) == 1 + 2  # the unsaved row goes, to be redone


def test_a_shorter_save_over_a_longer_one_reads_as_the_shorter(tmp_path: Path):
    with Checkpoint(tmp_path, "runup", COLUMNS, save_interval_s=0.0) as cp:
        cp.start()
        cp.append([_row(0)], 1, lambda: {"marker": "a long first save " * 20})
        cp.append([_row(1)], 2, lambda: {"marker": "short"})
    with Checkpoint(tmp_path, "runup", COLUMNS) as again:
        _, state = again.load()
    assert state == {"marker": "short", "rows": 2}
    # killed between the in-place write and the truncation: the old save's tail follows the new first line
    long_save = '{"marker": "' + "x" * 400 + '", "rows": 2}\n'
    cp.state_file.write_text('{"marker": "short", "rows": 1}\n' + long_save[len('{"marker": "short", "rows": 1}\n'):])
    with Checkpoint(tmp_path, "runup", COLUMNS) as again:
        _, state = again.load()
    assert state == {"marker": "short", "rows": 1}


def test_no_state_file_starts_afresh(tmp_path: Path):
    with Checkpoint(tmp_path, "sweep_down", COLUMNS) as cp:
        assert cp.load() == ([], None)
