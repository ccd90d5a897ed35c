"""Signals and time limits: raytracer.core.interrupts and the render's worker pool.

The end-to-end cases (a real ``python -m raytracer`` interrupted at 0.1 s and 2 s)
are in test_hostile.py.
"""

import importlib
import os
import signal
import sys
import time

import pytest

from raytracer.core import interrupts
from raytracer.scene import parse_scene

# The module (raytracer.render is also the function of that name).
render_module = importlib.import_module("raytracer.jobs.render")

SCENE = """(Material m (color 1 0 0) (ma .2) (ml .8))
(Sphere s (material m))
(Light p (type 2) (color 1 1 1))
(Camera c (n 1))
(G g (I c1 c) (I p1 p (T 0 5 0)) (I s1 s (T 0 0 -3)))
(Render g)
"""


def test_sigterm_and_sigint_raise_interrupted_while_handling():
    for signum, status in ((signal.SIGTERM, 143), (signal.SIGINT, 130)):
        with pytest.raises(interrupts.Interrupted) as info, interrupts.handling():
            os.kill(os.getpid(), signum)
            time.sleep(5)  # the handler runs at once and raises
        assert info.value.signum == signum and info.value.status == status
        assert isinstance(info.value, KeyboardInterrupt)


def test_handling_restores_the_previous_handlers():
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    with interrupts.handling(time_limit=100):
        assert signal.getsignal(signal.SIGTERM) not in before
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_the_time_limit_raises_time_limit_reached():
    started = time.perf_counter()
    with pytest.raises(interrupts.TimeLimitReached) as info, interrupts.handling(time_limit=0.2):
        time.sleep(5)
    assert time.perf_counter() - started < 3
    assert info.value.seconds == 0.2


def test_held_signals_arrive_after_the_block():
    order = []
    with pytest.raises(interrupts.Interrupted), interrupts.handling():
        with interrupts.held():
            os.kill(os.getpid(), signal.SIGTERM)
            order.append("still running")
        order.append("not reached")
    assert order == ["still running"]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["python", "-m", "raytracer", "s.scd", "o.png"], True),
        (["python", "-X", "importtime", "-m", "raytracer", "s.scd"], True),
        (["python", "-mraytracer"], True),
        (["/venv/bin/python", "/venv/bin/raytracer", "s.scd", "o.png"], True),
        (["python", "-m", "raytracer.study"], True),  # the study's command line too
        (["python", "-m", "raytracer.other"], False),
        (["python", "-m", "pytest"], False),
        (["python", "-c", "import raytracer"], False),
        (["python", "notebook.py"], False),
        (["python"], False),
    ],
)
def test_quiet_start_is_only_for_the_command_line(monkeypatch, argv, expected):
    monkeypatch.setattr(sys, "orig_argv", argv)
    assert interrupts._is_command_line() is expected


def test_quiet_start_leaves_other_programs_alone(monkeypatch):
    monkeypatch.setattr(sys, "orig_argv", ["python", "-m", "pytest"])
    before = signal.getsignal(signal.SIGINT)
    interrupts.quiet_start()
    assert signal.getsignal(signal.SIGINT) is before


def worker_pids() -> set[int]:
    """Living children of this process (the pool's workers)."""
    me, found = os.getpid(), set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == me and fields[0] != "Z":
                found.add(int(entry))
    return found


def test_an_interrupt_in_the_middle_of_a_pooled_render_ends_the_pool_at_once(monkeypatch):
    # The second tile that comes back raises, as a Ctrl-C would there: the pool's
    # workers must be gone when render_full's caller sees the exception, not
    # whenever the traceback is let go.
    before = worker_pids()
    calls = []
    real = render_module.Stats.merge

    def merge(self, other):
        calls.append(1)
        if len(calls) == 2:
            raise interrupts.Interrupted(signal.SIGINT)
        return real(self, other)

    monkeypatch.setattr(render_module.Stats, "merge", merge)
    scene = parse_scene(SCENE)
    with pytest.raises(interrupts.Interrupted):
        render_module.render(scene, size=(256, 256), spp=1, workers=2, memory=2**20)
    assert worker_pids() - before == set()
