"""bench_latency's wire-to-wire reckoning on a made-up stream, so that the figure it prints
is the stack's latency: each flip's first frame carries the new roll, and a controller that
answers every frame 2 ms later the REP-103 way (a positive roll takes thrust from the left
foot fan) is measured at 2 ms on every flip."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'bench'))
import bench_latency

RATE_HZ = 250.0
FRAMES_PER_FLIP = round(bench_latency.FLIP_PERIOD_S * RATE_HZ)


def test_every_flip_starts_on_its_first_frame():
    for k in range(0, 60 * 250):
        sign = bench_latency.flipping_roll(k / RATE_HZ).roll_deg > 0
        assert sign == ((k // FRAMES_PER_FLIP) % 2 == 0), k


def test_a_controller_answering_in_2_ms_measures_2_ms_on_every_flip():
    frames_ns = [k * 4_000_000 for k in range(30 * 250)]
    history, pulse = [], 1900.0
    for k, t_ns in enumerate(frames_ns):
        roll = bench_latency.flipping_roll(k / RATE_HZ).roll_deg
        pulse += -0.25 if roll > 0 else 0.25  # less left thrust on a positive roll
        history.append(((t_ns + 2_000_000) * 1e-9, 2, pulse))
    latencies = bench_latency.wire_to_wire(frames_ns, RATE_HZ, history, 2, 0)
    assert len(latencies) == len(frames_ns) // FRAMES_PER_FLIP - 1
    assert latencies == pytest.approx([2.0] * len(latencies), abs=1e-6)


def test_priority_goes_to_the_named_process_only(monkeypatch):
    """--priority NAME=PRIO: that process starts with realtime_priority, the others as the
    nodes start by default; a name the bench does not start, or a bad priority, is refused."""
    started = {}

    class Processes:
        def start(self, name, module, args):
            started[name] = args
    monkeypatch.setattr(bench_latency, 'PRIORITIES', dict(
        [bench_latency.named_priority('tvc_controller=20')]))
    bench_latency.start(Processes(), 'tvc_controller', 'm', mission='hover')
    bench_latency.start(Processes(), 'sim_plant', 'm', pacing='realtime')
    assert started['tvc_controller'] == ['--ros-args', '-p', 'mission:=hover',
                                         '-p', 'realtime_priority:=20']
    assert started['sim_plant'] == ['--ros-args', '-p', 'pacing:=realtime']
    for bad in ('tvc_contoller=20', 'probe=100', 'probe'):
        with pytest.raises(bench_latency.argparse.ArgumentTypeError):
            bench_latency.named_priority(bad)
