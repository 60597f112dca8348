"""Test session set-up: DDS stays on loopback, before any rclpy import; every test runs on
a ROS domain of its own (and the processes it starts with it), and every in-process ROS
test gets a Context of its own."""
import itertools
import os
import random

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))

import time

import pytest
import rclpy
from rclpy.context import Context

from jethr2_msgs_py import resources
from jethr2_msgs_py.robot_model import RobotModel, load_postures
from jethr2_msgs_py.ros_node import LeanExecutor

_DOMAINS = itertools.count(random.randint(0, 99))


@pytest.fixture(autouse=True)
def ros_domain(monkeypatch):
    """The next of domains 1-100: a process that an earlier test left shutting down (or its
    late samples) cannot reach into this test's nodes."""
    domain = str(1 + next(_DOMAINS) % 100)
    monkeypatch.setenv('ROS_DOMAIN_ID', domain)
    return domain


@pytest.fixture
def ros_context(ros_domain):
    context = Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


class Spinner:
    """Spins nodes on one context until a condition holds, with a deadline."""

    def __init__(self, context):
        self.executor = LeanExecutor(context=context)  # what run_node spins
        self.nodes = []

    def add(self, node):
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def until(self, condition, timeout_s=10.0, what='condition'):
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                what = what() if callable(what) else what  # a callable describes the state then
                raise AssertionError(f'timed out after {timeout_s} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.01)

    def call(self, client, request, timeout_s=10.0):
        self.until(client.service_is_ready, timeout_s, f'service {client.srv_name}')
        future = client.call_async(request)
        self.until(future.done, timeout_s, f'answer of {client.srv_name}')
        return future.result()

    def ask_until_success(self, client, request, timeout_s=10.0, what='success',
                          answer_s=2.0):
        """The first successful answer to request, asked again after a refusal and after
        answer_s without an answer: under load DDS can match a service's request path
        before its response path, and the answer to a request sent then is lost (rmw's
        service discovery race). For requests that may be repeated (arm, enable, pause)."""
        deadline = time.monotonic() + timeout_s
        self.until(client.service_is_ready, timeout_s, f'service {client.srv_name}')
        answer = None
        while time.monotonic() < deadline:
            future = client.call_async(request)
            asked = time.monotonic()
            while not future.done() and time.monotonic() - asked < answer_s:
                self.executor.spin_once(timeout_sec=0.01)
            if future.done():
                answer = future.result()
                if answer.success:
                    return answer
            else:
                client.remove_pending_request(future)
        last = f'the last answer: {answer.message!r}' if answer else 'no answer'
        raise AssertionError(f'timed out after {timeout_s} s waiting for {what} ({last})')

    def close(self):
        self.executor.shutdown()
        for node in self.nodes:
            node.destroy_node()


@pytest.fixture
def spinner(ros_context):
    spinner = Spinner(ros_context)
    yield spinner
    spinner.close()


@pytest.fixture(scope='session')
def robot_model():
    return RobotModel.from_file(resources.urdf_path())


@pytest.fixture(scope='session')
def postures():
    return load_postures(resources.config_path('postures.yaml'))[0]
