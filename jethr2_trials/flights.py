"""One campaign trial's flight, offline or through the ROS processes: the trial functions
that campaign's engines and the report's re-flights share."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any, Protocol

from jethr2_trials.analysis import compute_metrics, standing_time_s
from jethr2_trials.success import DURATION_S, FAULT_DURATION_S, HOVER_HEIGHT_M, HOVER_TIME_S


class Flown(Protocol):
    """What a flight needs of its campaign (campaign.Campaign)."""
    @property
    def condition(self) -> str: ...

    @property
    def mission(self) -> str: ...

    def controller_parameters(self) -> dict[str, Any]: ...


def fly_offline(campaign: Flown, seed: int, plant: dict,
                faults: Any = None) -> tuple[dict, int]:
    """The trial through the offline loop, with faults (jethr2_sim.faults.FaultSchedule)
    if given; raises TakeoffRefused."""
    from jethr2_trials.offline import fly
    control = campaign.controller_parameters()
    duration_s = DURATION_S[campaign.mission] if faults is None else FAULT_DURATION_S
    trial = fly(campaign.condition, standing_time_s(control) + duration_s, seed=seed,
                plant=plant, control=control, standing_s=0.0, faults=faults)
    metrics = compute_metrics(trial.recording(), duration_s,
                              HOVER_HEIGHT_M if campaign.mission == 'hover' else None,
                              HOVER_TIME_S)
    status = trial.controller.status
    if faults is not None:
        onset = faults.first_onset_ns()
        metrics['fault_detected_after_s'] = (
            round((status.fault_stamp_ns - onset) * 1e-9, 4)
            if onset is not None and status.fault_stamp_ns is not None else None)
    return metrics, status.counters['failsafes']


def fly_ros_scratch(campaign: Flown, index: int, seed: int, plant: dict,
             work_dir: str | None) -> tuple[dict, int]:
    """The trial through sim_plant, tvc_controller and the recorder; the failsafes from
    the controller's log."""
    with tempfile.TemporaryDirectory(dir=work_dir) as scratch:
        out = Path(scratch) / f'trial_{index:05d}'
        metrics, _ = fly_ros(campaign, seed, plant, out, lane=index)
        log = (out / 'tvc_controller.log').read_text(errors='replace')
    return metrics, log.count('phase failsafe')


def lane_domain(lane: int, ours: int) -> int:
    """The ROS domain of a flight in lane `lane` beside a process on domain `ours`: one of
    1-100, never ours, and another for each of 99 lanes in a row (flights side by side)."""
    return 1 + (ours + lane % 99) % 100


def fly_ros(campaign: Flown, seed: int, plant: dict, out: Path,
            lane: int) -> tuple[dict, Path]:
    """(metrics, bag) of a trial through the ROS processes in lockstep, into out, on the
    domain of its lane (lane_domain): flights side by side take other lanes."""
    from jethr2_trials.takeoff_trial import run_trial
    domain = lane_domain(lane, int(os.environ.get('ROS_DOMAIN_ID', '0')))
    return run_trial(campaign.condition, DURATION_S[campaign.mission], out, seed=seed,
                     plant_parameters=plant, env=dict(os.environ, ROS_DOMAIN_ID=str(domain)),
                     mission=campaign.mission, hover_height_m=HOVER_HEIGHT_M,
                     hover_time_s=HOVER_TIME_S)
