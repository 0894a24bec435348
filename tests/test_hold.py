"""hairgen/hold.py: a stage held while its file is there, by one caller of many, until released."""

from __future__ import annotations

import threading

from hairgen import hold
from tests.helpers.batch_fixtures import wait_for


def test_a_stage_waits_while_held_and_one_caller_takes_the_hold(tmp_path, monkeypatch):
    path = tmp_path / "hold"
    monkeypatch.setenv(hold.HOLD_ENV, f"decimate:{path}")
    hold.at("decimate")  # not armed: no file, no wait
    path.touch()
    hold.at("weld")  # another stage: no wait, the hold stays for decimate
    assert path.exists()
    waiting = threading.Thread(target=hold.at, args=("decimate",))
    waiting.start()
    taken = tmp_path / "hold.held"
    wait_for(taken.exists, 60, "the hold to be taken")
    assert not path.exists() and waiting.is_alive()
    hold.at("decimate")  # a second build at the stage: the hold is taken, it goes on
    taken.unlink()
    waiting.join(timeout=60)
    assert not waiting.is_alive()


def test_without_the_variable_nothing_waits(tmp_path, monkeypatch):
    monkeypatch.delenv(hold.HOLD_ENV, raising=False)
    (tmp_path / "hold").touch()
    hold.at("decimate")
    monkeypatch.setenv(hold.HOLD_ENV, "decimate")  # no path: nothing to hold on
    hold.at("decimate")
    assert (tmp_path / "hold").exists()
