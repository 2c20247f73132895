"""A bug in a service answers ``internal error: <Type>`` and is logged once per type
(``node.service_errors.InternalErrors``, used by every service of armdyn_node), on a real
node's logger: no log line per request, a traceback in the one line, none in the answer."""

from __future__ import annotations

import threading

from armdyn_ros.node.service_errors import InternalErrors


def fail(kind):
    try:
        raise kind("boom")
    except Exception as exc:   # the service callbacks catch exactly like this
        return exc


def test_logged_once_per_type_and_answered_every_time(harness, capfd):
    errors = InternalErrors(harness.node.get_logger())
    answers = [errors.report("~/inverse_dynamics", fail(KeyError)) for _ in range(5)]
    answers += [errors.report("~/inverse_dynamics", fail(ZeroDivisionError))]

    def concurrently():
        for _ in range(50):
            errors.report("~/forward_simulate", fail(KeyError))
    threads = [threading.Thread(target=concurrently) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert answers == ["internal error: KeyError"] * 5 + ["internal error: ZeroDivisionError"]
    assert all("boom" not in a and "Traceback" not in a for a in answers)
    log = capfd.readouterr().err
    assert log.count("internal error KeyError") == 1
    assert log.count("internal error ZeroDivisionError") == 1
    assert "~/inverse_dynamics: internal error KeyError: 'boom'" in log
    assert log.count("Traceback (most recent call last)") == 2
