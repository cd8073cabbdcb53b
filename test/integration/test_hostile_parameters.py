"""Hostile parameters set live on a running controller are refused and cannot stop the loop.

A motor plant and a Khan controller that knows the plant model run in lockstep; formulas that
hang or explode Python (issue 10, item 3), names the plant does not have (item 4) and absurd
magnitudes (item 5) go through the controller's own parameter services, as a user's
``hosm param set`` or ``ros2 param set`` would send them. Each is refused with a reason, the
old value stays, the plant keeps stepping, and SIGINT still ends the controller cleanly. One
plant and one controller, started once, take every test's values in turn (file order; the
last test stops the controller).
"""

from __future__ import annotations

import math

import pytest

from conftest import assert_clean_exit, executable, hosm

pytestmark = pytest.mark.ros

ANSWER_TIMEOUT = 20.0   # s for a parameter service to answer; a hanging formula never would


@pytest.fixture(scope='module')
def loop(module_ros):
    """Plant and controller running (the controller checks names against the motor model), for
    every test of the module: the probe, the environment, the controller, states and statuses."""
    from hosm_msgs.msg import ControllerStatus, PlantState
    probe = module_ros.probe
    module_ros.spawn([executable('motor_plant'), '--ros-args', '-p', 'duration:=0.0'], 'plant')
    controller = module_ros.spawn([executable('controller'), '--ros-args', '-p', 'use_sim_time:=true',
                                   '-p', 'plant_model:=motor'], 'controller')
    states = probe.collect(PlantState, '/plant/state')
    statuses = probe.collect(ControllerStatus, '/controller/status')
    probe.spin_until(lambda: len(statuses) > 50 and len(states) > 50, 30, 'the loop to run (discovery, first steps)')
    return probe, module_ros.env, controller, states, statuses


class Parameters:
    """The controller's parameter services, called from the probe node."""

    def __init__(self, probe, node: str = '/controller'):
        from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
        self.probe = probe
        self.set_client = probe.node.create_client(SetParameters, f'{node}/set_parameters')
        self.get_client = probe.node.create_client(GetParameters, f'{node}/get_parameters')
        self.describe_client = probe.node.create_client(DescribeParameters, f'{node}/describe_parameters')
        for client in (self.set_client, self.get_client, self.describe_client):
            probe.spin_until(lambda c=client: c.service_is_ready(), 30, f'the service {client.srv_name}')

    def _call(self, client, request, what: str):
        return self.probe.call(client, request, ANSWER_TIMEOUT, what)   # each request is idempotent

    def set(self, name: str, value):
        """The result of setting ``name`` to ``value`` (typed as the parameter is)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        kind = {str: Parameter.Type.STRING, float: Parameter.Type.DOUBLE}.get(type(value))
        if isinstance(value, list):
            kind = Parameter.Type.STRING_ARRAY if isinstance(value[0], str) else Parameter.Type.DOUBLE_ARRAY
        request = SetParameters.Request(parameters=[Parameter(name, kind, value).to_parameter_msg()])
        return self._call(self.set_client, request, f'the answer to setting {name} = {value!r:.60}').results[0]

    def get(self, name: str):
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        value = self._call(self.get_client, GetParameters.Request(names=[name]), f'the value of {name}').values[0]
        return parameter_value_to_python(value)

    def describe(self, name: str):
        from rcl_interfaces.srv import DescribeParameters
        return self._call(self.describe_client, DescribeParameters.Request(names=[name]),
                          f'the descriptor of {name}').descriptors[0]


def assert_refused_and_kept(params: Parameters, states, name: str, value, reason: str) -> None:
    """Refused with ``reason``, the old value kept, and the plant steps on afterwards."""
    before = params.get(name)
    result = params.set(name, value)
    assert not result.successful, f'{name} = {value!r:.80} was accepted'
    assert reason in result.reason, result.reason
    assert '\n' not in result.reason and 'Traceback' not in result.reason
    assert params.get(name) == before
    step = states[-1].step
    params.probe.spin_until(lambda: states[-1].step > step + 20, 20, f'the plant to step on after {name}')


HOSTILE_FORMULAS = [
    ('floor(9)**floor(9)**floor(9)', 'non-finite value'),          # the tracker's hang
    ('9**9**9 + omega', "'9 ** 9 ** 9' gives a non-finite value"),
    ('ceil(9.5)**ceil(9.5)**ceil(9.5)*e', 'non-finite value'),
    ('exp(exp(exp(exp(9))))', 'non-finite value'),
    ('sin(' * 60 + 'e' + ')' * 60, 'nested deeper than 40'),
    (' + '.join(['e'] * 300), 'longer than 1000 characters'),
    (' + '.join(['e*omega'] * 80), 'more than 200 terms'),
    ('(lambda: e)()', 'not allowed'),
    ('omega.__class__', 'Attribute is not allowed'),
    ("'e' * 10**9", 'only numbers are allowed'),
    ('1e999 * e', 'beyond +-1e+12'),
]


@pytest.fixture(scope='module')
def params(loop) -> Parameters:
    return Parameters(loop[0])


def test_hostile_formulas_are_refused_and_the_loop_goes_on(loop, params, tmp_path):
    probe, ros_env, controller, states, statuses = loop
    hacked = tmp_path / 'HACKED'
    shell = (f'__import__("os").system("touch {hacked}")', 'is not allowed')   # it would run in the node
    for formula, reason in [*HOSTILE_FORMULAS, shell]:
        assert_refused_and_kept(params, states, 'surfaces', [formula], reason)
        assert_refused_and_kept(params, states, 'gain_expressions', [f'u0 = {formula}'], reason)
    assert not hacked.exists()
    # the tracker's command line, through hosm param set: one line, exit status 1
    result = probe.run([executable('hosm'), 'param', 'set', '/controller', 'surfaces',
                        '["floor(9)**floor(9)**floor(9)"]'], ros_env)
    assert result.returncode == 1 and 'non-finite value' in result.stderr, result.stderr
    assert 'Traceback' not in result.stderr
    # a sound formula is still accepted and used from the next steps
    assert params.set('gain_expressions', ['u0 = 0.2 + 0.01*abs(cos(theta))']).successful
    probe.spin_until(lambda: 'u0' in statuses[-1].internal_names, 20, 'the gain expression in the status')
    u0 = statuses[-1].internal[statuses[-1].internal_names.index('u0')]
    assert 0.2 - 1e-12 <= u0 <= 0.21 + 1e-12


NAMES_THE_MOTOR_LACKS = [
    ('tracked_outputs', ['nosuch'], 'tracked_outputs: the plant has no output nosuch (it has theta, omega'),
    ('tracked_outputs', ['omgea'], 'no output omgea (did you mean omega?)'),
    ('surfaces', ['5*e + nosuch'], "unknown name 'nosuch'"),
    ('surfaces', ['5*e + omgea'], "unknown name 'omgea' (did you mean omega?"),
    ('gain_expressions', ['u0 = 0.2 + abs(thetta)'], "unknown name 'thetta' (did you mean theta"),
    ('feedforward', ['0.01*speed'], "unknown name 'speed' (did you mean speed_rpm"),
    ('surface_derivatives', ['domega'], "unknown name 'domega'"),
]


def test_names_the_plant_lacks_are_refused_when_set(loop, params):
    probe, ros_env, controller, states, statuses = loop
    for name, value, reason in NAMES_THE_MOTOR_LACKS:
        assert_refused_and_kept(params, states, name, value, reason)
    # names the motor has are accepted and used
    assert params.set('surfaces', ['4*e + omega + 0*speed_rpm']).successful
    n = len(statuses)
    probe.spin_until(lambda: len(statuses) > n + 50, 20, 'steps on the new surface')
    last = statuses[-1]
    assert last.sliding_variable[0] == pytest.approx(4 * last.error[0] + states[-1].output[1], abs=0.05)


ABSURD_VALUES = [
    ('lam', [1e308], 'lam must be <= 1e+06'),
    ('u0', [math.inf], 'u0 must be finite'),
    ('k', [-1e300], 'k must be > 0'),
    ('reference', [1e9], 'reference must be <= 1e+06'),
    ('u_max', [1e300], 'u_max must be <= 1e+06'),
    ('initial_command', [math.nan], 'initial_command must be finite'),
    ('reference_times', [1e12], 'reference_times must be <= 1e+09'),
]


def test_absurd_magnitudes_are_refused_and_stated_in_the_descriptor(loop, params):
    probe, ros_env, controller, states, statuses = loop
    for name, value, reason in ABSURD_VALUES:
        assert_refused_and_kept(params, states, name, value, reason)
    result = probe.run([executable('hosm'), 'param', 'set', '/controller', 'lam', '1e308'], ros_env)
    assert result.returncode == 1 and 'lam must be <= 1e+06' in result.stderr, result.stderr
    for name, low, high in (('lam', 0.0, 1e6), ('reference', -1e6, 1e6), ('u_min', -1e6, 1e6)):
        (span,) = params.describe(name).floating_point_range
        assert (span.from_value, span.to_value) == (low, high), name
    n = len(statuses)
    probe.spin_until(lambda: len(statuses) > n + 50, 20, 'further steps')
    assert max(abs(s.command[0]) for s in statuses) <= 0.294 + 1e-9        # lambda = 0.294 throughout
    got = hosm('param', 'get', '/controller', 'lam', env=ros_env)
    assert got.stdout.strip() == 'Double values are: [0.294]'
    assert_clean_exit(controller, controller.stop())


def test_sigint_still_ends_the_controller_cleanly(loop):
    controller = loop[2]
    assert_clean_exit(controller, controller.stop())
