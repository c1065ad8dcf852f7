"""C6 (issue 9): SIGINT, SIGTERM, SIGHUP: exit 130, a checkpoint, and ``--resume`` ends as if
never stopped."""
from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest

from search.cli import main

from conftest import (write_configs, cli, start, end_session, wait_until, data_rows,
                      rows_without_time)


# ------------------------------------------------------------------------ C6: interrupts

@pytest.fixture(scope="module")
def signals_reference(tmp_path_factory) -> Path:
    """The ``signals`` config run without interruption."""
    base = tmp_path_factory.mktemp("signals_reference")
    configs = write_configs(base / "cfg")
    out = base / "run"
    assert main(["run", str(configs.signals), "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP],
                         ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_c6_interrupt_checkpoints_and_resume_matches(tmp_path, capsys, cfg, signals_reference,
                                                     signum):
    """C6: a signal mid-run: exit 130, one stderr line saying how to resume (--resume), a
    checkpoint.json; --resume then ends with the pareto.csv, best.json and convergence.csv
    (wall time aside) of the uninterrupted run."""
    out, log = tmp_path / "run", tmp_path / "stderr.txt"
    process = start("run", cfg.signals, "--out", out, "--quiet", cwd=tmp_path, log=log)
    try:
        wait_until(lambda: data_rows(out / "convergence.csv") >= 2, process, "2 generations")
        process.send_signal(signum)
        process.wait(timeout=120)
    finally:
        end_session(process)
    err = log.read_text()
    assert process.returncode == 130, f"exit status {process.returncode}: {err!r}"
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and "--resume" in lines[0], err
    assert isinstance(json.loads((out / "checkpoint.json").read_text()), dict)
    assert not list(out.glob("*.pkl"))
    assert not (out / "best.json").exists(), "interrupted before the end, as intended"

    status, _, err = cli(capsys, "run", cfg.signals, "--out", out, "--quiet", "--resume")
    assert status == 0, err
    for name in ("pareto.csv", "best.json"):
        assert (out / name).read_bytes() == (signals_reference / name).read_bytes(), name
    assert rows_without_time(out / "convergence.csv") == rows_without_time(
        signals_reference / "convergence.csv")
