"""Metrics against values computed by hand on synthetic signals."""

import math
from pathlib import Path

import numpy as np
import pytest

from hosm_ros.bag import metrics

DT = 1e-3


def first_order(tau=0.2, r=2.0, duration=5.0):
    t = np.arange(0, duration, DT)
    return t, r * (1 - np.exp(-t / tau))


def test_first_order_step_response():
    tau, r = 0.2, 2.0
    t, y = first_order(tau, r)
    m = metrics.segment_metrics(t, y, r, u=np.zeros_like(t), s=r - y, dt=DT, y0=0.0)
    assert m.rise_time == pytest.approx(tau * math.log(9), abs=2 * DT)         # 10 % -> 90 %
    assert m.settling_time == pytest.approx(tau * math.log(50), abs=2 * DT)    # 2 % band
    assert m.overshoot_percent == 0.0
    # held samples: geometric sums of r q^k, q = exp(-dt/tau) (-> r tau, r^2 tau / 2, r tau^2)
    q = math.exp(-DT / tau)
    assert m.iae == pytest.approx(r * DT / (1 - q), rel=1e-6)
    assert m.ise == pytest.approx(r * r * DT / (1 - q * q), rel=1e-6)
    assert m.itae == pytest.approx(r * DT * DT * q / (1 - q) ** 2, rel=1e-6)
    assert m.iae == pytest.approx(r * tau, rel=5e-3)
    assert abs(m.steady_state_error) < 1e-8
    assert m.sup_s_after_convergence == pytest.approx(0.02 * r, rel=0.05)


def test_second_order_overshoot():
    zeta, wn, r = 0.3, 10.0, 1.0
    t = np.arange(0, 3, DT)
    wd = wn * math.sqrt(1 - zeta ** 2)
    y = r * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * t)))
    m = metrics.segment_metrics(t, y, r, np.zeros_like(t), np.zeros_like(t), DT, y0=0.0)
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))
    assert m.overshoot_percent == pytest.approx(expected, rel=1e-3)
    assert metrics.overshoot_percent(-y, 0.0, -r) == pytest.approx(expected, rel=1e-3)  # a step down


def test_square_wave_chattering():
    amplitude, freq, duration = 0.3, 100.0, 2.0
    t = np.arange(0, duration, DT)
    u = amplitude * np.sign(np.sin(2 * np.pi * freq * t + 1e-9))
    m = metrics.segment_metrics(t, np.zeros_like(t), 0.0, u, u, DT)
    assert m.chattering_tv_per_s == pytest.approx(4 * amplitude * freq, rel=0.02)   # two jumps of 2A a period
    assert m.chattering_hf_fraction > 0.99                                           # all above 50 Hz
    assert m.control_energy == pytest.approx(amplitude ** 2 * duration, rel=1e-3)
    slow = 0.3 * np.sin(2 * np.pi * 1.0 * t)
    assert metrics.high_frequency_fraction(slow, DT, 50.0) < 1e-3


def test_saturation_and_not_settled():
    t = np.arange(0, 1, DT)
    u = np.linspace(-20, 20, len(t))
    applied = np.clip(u, -10, 10)
    m = metrics.segment_metrics(t, t, 5.0, u, u, DT, y0=0.0, applied=applied)
    assert m.saturated_samples == int(np.sum(np.abs(u) > 10))
    assert math.isnan(m.settling_time) and math.isnan(m.sup_s_after_convergence)
    assert 'segment' in metrics.format_table([m])


def test_progress_bar_draws_only_on_a_terminal():
    import io

    from hosm_ros.cli.progress import Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty, pipe = Terminal(), io.StringIO()
    for stream in (tty, pipe):
        bar = Progress('reading', stream, delay=0.0)
        bar(0, 10)
        bar(10, 10)
    assert '100%' in tty.getvalue() and '10/10' in tty.getvalue() and tty.getvalue().endswith('\n')
    assert pipe.getvalue() == ''


def test_progress_bar_stays_silent_for_a_short_operation_and_keeps_its_min_interval():
    import io
    import time

    from hosm_ros.cli.progress import Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    quick = Terminal()
    bar = Progress('reading', quick)            # default: shown after 1 s only
    for done in range(0, 1001, 100):
        bar(done, 1000)
    assert quick.getvalue() == '', 'an operation shorter than the delay draws nothing'
    slow = Terminal()
    bar = Progress('reading', slow, min_interval=3600.0, delay=0.0)
    start = time.monotonic()
    for done in range(1, 1000):
        bar(done, 1000)
    assert time.monotonic() - start < 3600.0
    # the first draw, then none within the hour's interval until the end
    assert slow.getvalue().count('\r') <= 2, slow.getvalue()
    bar(1000, 1000)
    assert '1000/1000' in slow.getvalue()


def _second_order(t, y0, r, wn=12.0, zeta=0.4):
    """The step response from y0 to r of wn^2 / (s^2 + 2 zeta wn s + wn^2), from python-control."""
    import control
    _, y = control.step_response(control.tf([wn ** 2], [1, 2 * zeta * wn, wn ** 2]), T=t - t[0])
    return y0 + (r - y0) * y


def switching_run():
    """khan steps the output 0 -> 1 (0..2 s), pid takes over the settled output at 2 s, and at
    3 s steps it 1 -> 0.5 (until 4 s); pid's first command differs from khan's last by 0.3."""
    from hosm_ros.bag.run_data import ControllerTrace, Run
    n = 4000
    t = np.arange(n) * DT
    r = np.where(t < 3.0, 1.0, 0.5)
    y = np.where(t < 3.0, _second_order(t, 0.0, 1.0), 0.0)
    late = t >= 3.0
    y[late] = _second_order(t[late], y[late.argmax() - 1], 0.5)
    e = y - r
    u_khan = 0.2 + 0.01 * np.sign(np.sin(300 * t))
    u_pid = np.full(n, 0.5)
    commands = {k: np.array([u_khan[k] if t[k] < 2.0 else u_pid[k]]) for k in range(n)}
    trace = dict(t=t, step=np.arange(n), reference=r[:, None], error=e[:, None], s=e[:, None])
    khan = ControllerTrace('/khan/status', 'khan', 'khan', active=t < 2.0, command=u_khan[:, None], **trace)
    pid = ControllerTrace('/pid/status', 'pid', 'pid', active=t >= 2.0, command=u_pid[:, None], **trace)
    return Run(Path('switching'), None, {'khan': khan, 'pid': pid}, commands), t, y, r, u_khan, u_pid


def test_a_segment_that_starts_at_a_switch_gets_takeover_figures_not_step_figures():
    run, t, y, r, u_khan, u_pid = switching_run()
    rows = metrics.segments(run)
    assert [(m.controller, m.kind) for m in rows] == [('khan', 'set point'), ('pid', 'switch'), ('pid', 'set point')]
    switch = rows[1]
    at = slice(2000, 3000)
    # the step figures of a "step" of nearly zero would be noise divided by noise
    assert metrics.overshoot_percent(y[at], float(y[1999]), 1.0) > 100.0 or abs(1.0 - y[1999]) < 1e-3
    for name in ('rise_time', 'settling_time', 'overshoot_percent', 'step_size'):
        assert math.isnan(getattr(switch, name)), name
    assert switch.bump == pytest.approx(abs(u_pid[2000] - u_khan[1999]), abs=1e-12)
    assert switch.iae == pytest.approx(np.sum(np.abs(y[at] - r[at])) * DT, rel=1e-12)
    assert switch.ise == pytest.approx(np.sum((y[at] - r[at]) ** 2) * DT, rel=1e-12)
    assert switch.sup_s_after_convergence == pytest.approx(np.max(np.abs(y[at] - r[at])), rel=1e-12)
    assert switch.chattering_tv_per_s == 0.0, 'a constant command does not chatter'
    assert math.isnan(rows[0].bump) and math.isnan(rows[2].bump)
    table = metrics.format_table(rows)
    assert 'switch' in table and 'no step to respond to' in table


def test_segments_without_spectra_and_with_a_given_dt_keep_every_other_figure():
    # a sweep asks for no high-frequency shares of the segments and gives the dt it ran at
    import dataclasses
    run, *_ = switching_run()
    full = metrics.segments(run)
    lean = metrics.segments(run, hf_cutoff=None, dt=DT)
    assert len(lean) == len(full) and all(math.isfinite(m.chattering_hf_fraction) for m in full)
    for a, b in zip(full, lean):
        assert math.isnan(b.chattering_hf_fraction)
        for field in dataclasses.fields(a):
            x, y = getattr(a, field.name), getattr(b, field.name)
            if field.name == 'chattering_hf_fraction' or (isinstance(x, float) and math.isnan(x)):
                continue
            if isinstance(x, str):
                assert x == y, field.name
            else:   # dt: the median time step, to rounding
                assert x == pytest.approx(y, rel=1e-12, abs=1e-15), field.name
    doubled = metrics.segments(run, hf_cutoff=None, dt=2 * DT)
    assert doubled[0].iae == pytest.approx(2 * lean[0].iae, rel=1e-12)   # the given dt is the one used


@pytest.mark.parametrize('row', [0, 2])
def test_step_figures_agree_with_python_control_step_info(row):
    """The set-point segments (0 -> 1 from the start, 1 -> 0.5 under pid) against
    ``control.step_info`` on the same samples, normalised to a unit step."""
    import control
    run, t, y, r, _, _ = switching_run()
    m = metrics.segments(run)[row]
    at = slice(0, 2000) if row == 0 else slice(3000, 4000)
    y0 = 0.0 if row == 0 else float(y[2999])
    ref = float(r[at][0])
    unit = (y[at] - y0) / (ref - y0)
    expected = control.step_info(unit, T=t[at] - t[at][0], yfinal=1.0, SettlingTimeThreshold=0.02,
                                 RiseTimeLimits=(0.1, 0.9))
    assert m.kind == 'set point' and m.step_size == pytest.approx(ref - y0)
    assert m.rise_time == pytest.approx(expected['RiseTime'], abs=DT)
    assert m.settling_time == pytest.approx(expected['SettlingTime'], abs=DT)
    assert m.overshoot_percent == pytest.approx(expected['Overshoot'], rel=1e-9)
    assert m.overshoot_percent > 20.0, 'zeta = 0.4 overshoots by about 25 %'
