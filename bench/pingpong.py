"""The naive rclpy ping-pong: the baseline the closed loop's rate is compared with.

Two processes, each a node spun by rclpy's ``SingleThreadedExecutor``; the ping node sends a
``std_msgs/Float64MultiArray`` as large (serialized) as a motor ``PlantState``, the pong node
answers each with one as large as a ``ControlCommand``; reliable, volatile, keep-last 10. It is
what a first rclpy loop between a plant and a controller would be, with nothing of this
project in it. Usage: ``python bench/pingpong.py [seconds]`` prints round trips per second.
``ping`` and ``pong`` (the two roles) are run by it as subprocesses on one ROS domain.
"""

from __future__ import annotations

import os
import random
import subprocess
import sys
import time


def _sizes() -> tuple[int, int]:
    """Serialized bytes of a motor PlantState and ControlCommand as the nodes publish them."""
    from rclpy.serialization import serialize_message

    from hosm_msgs.msg import ControlCommand, PlantState
    from plant_sim import MODELS
    model, _ = MODELS['motor']
    state = PlantState(plant='motor', mode='lockstep', run_id='motor_position-0123abcd',
                       state_names=list(model.state_names), state=[0.0] * len(model.state_names),
                       output_names=list(model.output_names), output=[0.0] * len(model.output_names),
                       input_names=list(model.input_names), input=[0.0] * len(model.input_names),
                       disturbance_names=list(model.disturbance_names),
                       disturbance=[0.0] * len(model.disturbance_names))
    command = ControlCommand(controller='controller', run_id='motor_position-0123abcd',
                             input_names=list(model.input_names), input=[0.0] * len(model.input_names))
    return len(serialize_message(state)), len(serialize_message(command))


def _array(size: int):
    """A Float64MultiArray whose serialization is ``size`` bytes (to 8 bytes)."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray
    empty = len(serialize_message(Float64MultiArray()))
    return Float64MultiArray(data=[0.0] * max(0, (size - empty) // 8))


def _role(role: str, seconds: float, size: int) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray
    rclpy.init()
    node = rclpy.create_node(role)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    out = 'ping' if role == 'ping' else 'pong'
    pub = node.create_publisher(Float64MultiArray, out, qos)
    msg = _array(size)
    count = 0
    last = [time.monotonic()]

    def answer(_incoming) -> None:
        nonlocal count
        count += 1
        last[0] = time.monotonic()
        pub.publish(msg)

    node.create_subscription(Float64MultiArray, 'pong' if role == 'ping' else 'ping', answer, qos)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    if role == 'pong':
        # answer until the pings have stopped for 2 s (or none came at all in time)
        deadline = time.monotonic() + seconds + 60
        while time.monotonic() < deadline and (count == 0 or time.monotonic() - last[0] < 2.0):
            executor.spin_once(timeout_sec=0.1)
        return 0
    while pub.get_subscription_count() == 0 or node.count_publishers('pong') == 0:
        executor.spin_once(timeout_sec=0.05)
    pub.publish(msg)
    start = time.monotonic()
    while time.monotonic() - start < seconds:
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() - last[0] > 1.0:      # the first ping went to a reader not yet matched
            last[0] = time.monotonic()
            pub.publish(msg)
    print(f'{count / (time.monotonic() - start):.0f} round trips/s')
    return 0


def measure(seconds: float = 5.0, domain: int | None = None) -> float:
    """Round trips per second of the naive ping-pong, run now on ROS domain ``domain``; without
    one, on a domain nobody else on this machine uses, claimed for the run as ``hosm launch``
    claims its own (so that no test or launch started meanwhile joins it)."""
    if domain is None:
        from hosm_ros.domain import claim_free
        claim = claim_free(random.randrange(1, 100))
        try:
            return measure(seconds, claim.domain)
        finally:
            claim.release()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
    state, command = _sizes()
    me = [sys.executable, __file__]
    pong = subprocess.Popen(me + ['pong', str(seconds), str(command)], env=env)
    try:
        ping = subprocess.run(me + ['ping', str(seconds), str(state)], env=env, capture_output=True, text=True,
                              timeout=seconds + 60)
    finally:
        pong.wait(timeout=30)
    if ping.returncode != 0:
        raise SystemExit(f'ping-pong failed:\n{ping.stderr[-2000:]}')
    return float(ping.stdout.split()[0])


if __name__ == '__main__':
    if len(sys.argv) > 1 and sys.argv[1] in ('ping', 'pong'):
        sys.exit(_role(sys.argv[1], float(sys.argv[2]), int(sys.argv[3])))
    print(f'{measure(float(sys.argv[1]) if len(sys.argv) > 1 else 5.0):.0f} round trips/s')
