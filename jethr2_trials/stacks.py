"""What a trial flies: one Stack interface, in the crazyswarm2 manner of backends behind one
interface, with two versions.

- SimStack: sim_plant (paused, in the pacing asked for) and tvc_controller on sim time;
  the flight is so many seconds of sim time, paused again at the end.
- HilStack: hil_plant behind the devices' wire protocols, flown by the hardware stack in
  real time (imu_driver, range_driver, odrive_bridge on slcan, fan_bridge, tvc_controller),
  armed as on the robot: ODrive enable, controller arm, fan_bridge arm.

takeoff_trial.run_trial starts a stack, the recorder beside it, and asks the stack at each
step of the trial what its backend does there.
"""
import time

from std_srvs.srv import SetBool

from jethr2_trials.processes import ros_args
from jethr2_trials.trial_client import STARTUP_TIMEOUT_S, call_until_success

HIL_DEVICES = ('ins550', 'maestro', 'tfmini', 'slcan')
# The simulated world keeps the wall clock whatever the stack under test does, as a HIL
# simulator on its own machine would: on the machine they share, hil_plant runs at this
# SCHED_FIFO priority where the system permits (it warns and runs on where not), and the
# stack at its defaults. --plant-param realtime_priority=0 turns it off.
HIL_PLANT_REALTIME_PRIORITY = 10
# how long a recorder that fell behind on a loaded machine may take to catch up, the settle
# included (10 s ran out in a loaded CI: four processes on two cores beside two busy loops)
CATCH_UP_TIMEOUT_S = 60.0


class SimStack:
    name = 'sim'
    sim_time = True  # the nodes and the recorder run on /clock

    def __init__(self, pacing='lockstep'):
        self.pacing = pacing

    def plant_defaults(self):
        return {}

    def start(self, processes, client, out, plant_args, controller_args):
        processes.start('sim_plant', 'jethr2_sim.plant_node', ros_args(
            pacing=self.pacing, start_paused=True, **plant_args))
        processes.start('tvc_controller', 'jethr2_control.tvc_node',
                        ros_args(**controller_args))

    def services(self, client):
        """The services the trial calls besides arm and takeoff."""
        return (client.pause,)

    def before_arm(self, client, processes):
        client.wait_for(lambda: client.sim_time_ns is not None, STARTUP_TIMEOUT_S,
                        '/clock', processes)

    def after_arm(self, client, processes):
        pass

    def fly(self, client, processes, flight_s):
        """Flies flight_s from the takeoff command, then leaves the streams stopped for the
        recorder to catch up; returns the real-time factor of the flight."""
        end_ns = client.sim_time_ns + int(flight_s * 1e9)
        client.call(client.pause, SetBool.Request(data=False), processes)
        flight_start = time.monotonic()
        client.wait_for(lambda: client.sim_time_ns >= end_ns, 30.0 + 20.0 * flight_s,
                        f'{flight_s:g} s of sim time', processes)
        real_time_factor = flight_s / (time.monotonic() - flight_start)
        client.call(client.pause, SetBool.Request(data=True), processes)
        client.wait_for(client.recorder_caught_up(), CATCH_UP_TIMEOUT_S,
                        'the recorder to catch up', processes)
        return real_time_factor

    def metrics(self, plant_args):
        return {'pacing': self.pacing}


class HilStack:
    name = 'hil'
    sim_time = False  # the devices and the stack run on the wall clock

    def __init__(self, stack_priority=0):
        self.stack_priority = stack_priority

    def plant_defaults(self):
        return {'realtime_priority': HIL_PLANT_REALTIME_PRIORITY}

    def start(self, processes, client, out, plant_args, controller_args):
        """hil_plant with its devices' ptys in out/devices, then the hardware stack on them,
        each with its defaults but the port; stack_priority > 0: each of them at that
        SCHED_FIFO priority (realtime_priority), as on a robot's computer set up for it."""
        links = {name: out / 'devices' / name for name in HIL_DEVICES}
        processes.start('hil_plant', 'jethr2_sim.hil_node', ros_args(
            **{f'{name}_link': str(link) for name, link in links.items()}, **plant_args))
        client.wait_for(lambda: all(link.exists() for link in links.values()),
                        STARTUP_TIMEOUT_S, "hil_plant's devices", processes)
        scheduling = {'realtime_priority': self.stack_priority} if self.stack_priority else {}
        processes.start('imu_driver', 'jethr2_hw.ins550.node', ros_args(
            port=str(links['ins550']), **scheduling))
        processes.start('range_driver', 'jethr2_hw.tfmini.node', ros_args(
            port=str(links['tfmini']), **scheduling))
        processes.start('odrive_bridge', 'jethr2_hw.odrive.node', ros_args(
            can_interface='slcan', can_channel=str(links['slcan']), **scheduling))
        processes.start('fan_bridge', 'jethr2_hw.fans.node', ros_args(
            port=str(links['maestro']), **scheduling))
        processes.start('tvc_controller', 'jethr2_control.tvc_node', ros_args(
            **{**scheduling, **controller_args}))

    def services(self, client):
        return (client.odrive_enable, client.fan_bridge_arm)

    def before_arm(self, client, processes):
        """The joints hold the posture in closed loop before the controller arms."""
        call_until_success(client, client.odrive_enable, SetBool.Request(data=True), processes,
                           'ODrive enable')

    def after_arm(self, client, processes):
        """The controller commands zero thrust once armed: what the bridge arms on."""
        call_until_success(client, client.fan_bridge_arm, SetBool.Request(data=True), processes,
                           'fan_bridge arm')

    def fly(self, client, processes, flight_s):
        end = time.monotonic() + flight_s
        client.wait_for(lambda: time.monotonic() >= end, flight_s + 10.0,
                        f'{flight_s:g} s of flight', processes)
        # the devices go quiet with their plant, and then a recorder that fell behind in
        # real time can catch up before it stops (what pausing does in sim); but fan_bridge
        # reports fan_states on its own output timer, plant or not
        processes.stop('hil_plant')
        processes.stop('fan_bridge')
        client.wait_for(client.recorder_caught_up(), CATCH_UP_TIMEOUT_S,
                        'the recorder to catch up', processes)
        return 1.0  # the devices run on the wall clock

    def metrics(self, plant_args):
        """What the real-time processes ran at: runs compare only alike."""
        return {'pacing': 'realtime',
                'plant_realtime_priority': plant_args.get('realtime_priority', 0),
                'stack_priority': self.stack_priority}


BACKENDS = ('sim', 'hil')


def make_stack(backend, pacing='lockstep', stack_priority=0):
    return HilStack(stack_priority) if backend == 'hil' else SimStack(pacing)
