"""A trial's node process: `python -m jethr2_trials.trial_child RUNNER_PID MODULE ARGS...`
runs MODULE as __main__ with ARGS, once it has asked the kernel for a SIGTERM when the
runner that started it is gone (Linux's PR_SET_PDEATHSIG). A runner that is killed cannot
stop its children, which run in sessions of their own: without this they would run on,
orphaned, holding their DDS participants and, on the hardware stack, the devices. A node
ends on SIGTERM as on Ctrl-C (ros_node.run_node)."""
import ctypes
import os
import runpy
import signal
import sys

PR_SET_PDEATHSIG = 1  # linux/prctl.h


def main():
    runner_pid, module = int(sys.argv[1]), sys.argv[2]
    if ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM) != 0:
        sys.exit(f'prctl(PR_SET_PDEATHSIG): {os.strerror(ctypes.get_errno())}')
    if os.getppid() != runner_pid:  # the runner died before the request was made
        sys.exit(f'the trial runner {runner_pid} is gone; {module} does not start')
    sys.argv = [module, *sys.argv[3:]]
    runpy.run_module(module, run_name='__main__', alter_sys=True)


if __name__ == '__main__':
    main()
