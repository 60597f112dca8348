"""ODrive figures: codec frames/s; odrive_bridge's CPU with 10 axes at 250 Hz, as a process
with the emulated axes behind slcan on a pty, and on python-can's virtual bus (no slcan
cost: the axes then run in the bridge's process, their thread's CPU taken out); and the bus
load the bridge computes for that traffic at 1 Mbit/s.
Run: ./tasks bench odrive (figures: bench/README.md)."""
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from proc_cpu import cpu_seconds
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from jethr2_hw.odrive import cansimple as cs
from jethr2_hw.odrive.joints import load_joint_axes
from jethr2_msgs_py import (
    contract,
    qos,
    resources,
)
from jethr2_msgs_py.convert import joint_state_msg
from jethr2_sim.emulators.odrive import OdriveEmulator
from jethr2_sim.emulators.slcan import SlcanDevice

FRAMES = 100000
RUN_S = 10.0


def codec():
    start = time.perf_counter()
    for k in range(FRAMES):
        _, data, _ = cs.set_input_pos(k % 10, k * 1e-3, 0.5, -0.1)
        cs.decode_set_input_pos(data)
    rate = FRAMES / (time.perf_counter() - start)
    print(f'CAN Simple codec: {rate:.0f} Set_Input_Pos frames/s encoded and decoded')


def virtual_bridge(channel):
    """The subprocess of the virtual-bus figure: the emulated axes on a python-can
    `virtual` bus (in-process only) beside odrive_bridge's node; the emulator thread's id
    goes to stdout, so that the bench can take its CPU out of the process's."""
    import can

    from jethr2_hw.odrive.node import main
    emulator = OdriveEmulator(can.Bus(interface='virtual', channel=channel), range(10))
    emulator.start()
    print(emulator._thread.native_id, flush=True)
    main(['odrive_bridge', '--ros-args', '-p', 'can_interface:=virtual', '-p', f'can_channel:={channel}'])
    emulator.stop()


def bridge_at_250_hz(interface):
    """odrive_bridge's CPU over RUN_S of commands to every axis at 250 Hz, each joint
    swinging within its limits (a command beyond one is refused whole, and a refusal is
    cheaper than a command). interface: 'slcan' (a process, the axes behind a pty) or
    'virtual' (the axes in the bridge's process, their thread's CPU taken out)."""
    folder = tempfile.mkdtemp()
    device = emulator = None
    if interface == 'slcan':
        device = SlcanDevice(Path(folder) / 'can0')
        emulator = OdriveEmulator(device, range(10))
        emulator.start()
        bridge = subprocess.Popen(
            [sys.executable, '-m', 'jethr2_hw.odrive.node', '--ros-args',
             '-p', 'can_interface:=slcan', '-p', f'can_channel:={device.pty.link}'],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

        def cpu():
            return cpu_seconds(bridge.pid)
    else:
        bridge = subprocess.Popen(
            [sys.executable, __file__, '--virtual-bridge', f'bench{os.getpid()}'],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        emulator_thread = int(bridge.stdout.readline())

        def cpu():
            return cpu_seconds(bridge.pid) - cpu_seconds(bridge.pid, emulator_thread)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    loads = []
    node.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, lambda m: loads.extend(
        {kv.key: kv.value for kv in s.values} for s in m.status if s.name == 'odrive_bridge: bus'), 10)
    commands = node.create_publisher(JointState, contract.TOPIC_JOINT_COMMANDS, qos.COMMANDS)
    enable = node.create_client(SetBool, contract.SERVICE_ODRIVE_ENABLE)
    swings = {name: ((axis.limits[0] + axis.limits[1]) / 2,
                     min(0.2, (axis.limits[1] - axis.limits[0]) / 4))
              for name, axis in load_joint_axes(resources.config_path('joints.yaml'),
                                                contract.JOINT_NAMES).items()}
    try:
        while not enable.service_is_ready():
            executor.spin_once(timeout_sec=0.1)
        deadline = time.monotonic() + 30.0
        while True:  # the bridge answers "CAN bus not open" until slcan has opened (2 s)
            future = enable.call_async(SetBool.Request(data=True))
            while not future.done():
                executor.spin_once(timeout_sec=0.05)
            if future.result().success:
                break
            if time.monotonic() > deadline:
                raise SystemExit(f'enable failed: {future.result().message}')
        cpu_before, start = cpu(), time.monotonic()
        next_send, loads_before = start, len(loads)
        while (t := time.monotonic() - start) < RUN_S:
            if time.monotonic() >= next_send:
                angles = {name: centre + swing * math.sin(t)
                          for name, (centre, swing) in swings.items()}
                commands.publish(joint_state_msg(0, angles.keys(), position=angles.values()))
                next_send += 1 / 250
            executor.spin_once(timeout_sec=0)
        share = (cpu() - cpu_before) / (time.monotonic() - start)
        load = loads[-1] if len(loads) > loads_before else {}
    finally:
        bridge.send_signal(signal.SIGINT)
        bridge.wait(30)
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
        if emulator is not None:
            emulator.stop()
            device.shutdown()
    where = ('over slcan (a pty: each frame a text line; socketcan on the robot costs less)'
             if interface == 'slcan' else 'on the virtual bus, the emulated axes\' thread taken out')
    print(f'odrive_bridge, 10 axes at 250 Hz {where}: {100 * share:.0f} % of a core')
    print(f'  bus load the bridge computes at 1 Mbit/s: {load.get("bus_load_typical_pct")} % '
          f'typical, {load.get("bus_load_worst_pct")} % worst case, {load.get("frames_per_s")} '
          f'frames/s; commands refused: {load.get("rejected_commands", "?")}')


def reference_load():
    traffic = {8: 10 * 2 * 250 + 10 * 10}
    print(f'reference arithmetic for 5000 + 100 frames/s: '
          f'{100 * cs.bus_load(traffic, 1e6, "typical"):.1f} % typical, '
          f'{100 * cs.bus_load(traffic, 1e6, "worst"):.1f} % worst case')


if __name__ == '__main__':
    if sys.argv[1:2] == ['--virtual-bridge']:
        virtual_bridge(sys.argv[2])
    else:
        codec()
        bridge_at_250_hz('slcan')
        bridge_at_250_hz('virtual')
        reference_load()
