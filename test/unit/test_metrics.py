"""Metrics against values computed by hand on synthetic signals."""

import math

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
