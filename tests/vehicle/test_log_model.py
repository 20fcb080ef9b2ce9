"""What `slflc identify` reads from a log's residuals: the estimate's velocity noise from its
spectrum (white noise, a simulated vehicle's, is white; first-order Gauss-Markov noise, an EKF's,
has its corner), and the attitude disturbance's correlation time."""

import numpy as np
import pytest
from scipy import signal

from slflc.vehicle import multirotor_model as mm


def _hover(noise, model_only=False):
    """A vehicle hovering still (attitude level, the hover command) whose velocity estimate is
    ``noise`` (n, 3), logged at 100 Hz: the noise found with the model that explains it but for
    the noise (that model, where ``model_only``)."""
    n = len(noise)
    t = np.arange(n) * 0.01
    model = mm.ThrustDragWind(hover_thrust=0.5, thrust_loss_per_minute=0.0, drag_per_mass=0.0, wind_x=0.0,
                              wind_y=0.0, horizontal_thrust_ratio=1.0, vertical_drag_per_mass=0.0,
                              thrust_offset=0.0, **{k: 0.0 for k in (
                                  "hover_thrust_std", "thrust_loss_per_minute_std", "drag_per_mass_std",
                                  "wind_x_std", "wind_y_std", "horizontal_thrust_ratio_std",
                                  "vertical_drag_per_mass_std", "thrust_offset_std")}, samples=n)
    if model_only:
        return model
    zero = np.zeros(n)
    return mm.estimate_noise(t, noise, (zero, zero, zero), np.full(n, 0.5), model, 0.0)


def _unmodelled_motion(n, rng):
    """A slow motion that the model does not explain (gusts through two 0.2 Hz lags, 0.1 m/s):
    the model's error, which the residual's spectrum shows at low frequency as a low-pass
    noise would."""
    a = np.exp(-2 * np.pi * 0.2 * 0.01)
    slow = signal.lfilter([(1 - a) ** 2], [1.0, -2 * a, a * a], rng.normal(0.0, 1.0, (n, 3)), axis=0)
    return 0.1 * slow / slow.std(axis=0)


def test_white_velocity_noise_is_white_and_of_its_size():
    rng = np.random.default_rng(1)
    noise = rng.normal(0.0, 0.02, (30_000, 3))
    found = _hover(noise + _unmodelled_motion(len(noise), rng))
    assert found.bandwidth_hz == found.nyquist_hz == pytest.approx(50.0)
    # integrated from NOISE_FLOOR_HZ (all but 1 % of white noise's band): the slow motion's tail
    # above it adds (0.024 here; 0.020 without the motion)
    assert 0.019 < found.velocity_noise < 0.026


def test_gauss_markov_velocity_noise_has_its_corner():
    corner, h = 1.0, 0.01
    a = np.exp(-2 * np.pi * corner * h)
    rng = np.random.default_rng(2)
    noise = signal.lfilter([np.sqrt(1 - a * a)], [1.0, -a], rng.normal(0.0, 1.0, (30_000, 3)), axis=0) * 0.05
    found = _hover(noise + _unmodelled_motion(len(noise), rng))  # noise of sd 0.05
    assert found.bandwidth_hz < found.nyquist_hz / 10
    assert found.bandwidth_hz == pytest.approx(corner, rel=0.5)


def test_the_attitude_disturbance_correlation_time_is_recovered():
    """A first-order Gauss-Markov disturbance of 0.4 s, in 20 pieces of 30 s at 50 Hz (the
    spread of the estimate over seeds there: about 10 %)."""
    rng = np.random.default_rng(3)
    h, T = 0.02, 0.4
    a = np.exp(-h / T)
    times, residuals = [], []
    for _ in range(20):
        times.append(np.arange(1500) * h)
        residuals.append(signal.lfilter([1.0], [1.0, -a], rng.normal(0.0, 0.01, 1500)))
    assert mm.disturbance_time(times, residuals) == pytest.approx(T, rel=0.2)


def _wind_change_persistence(correlation_s, seed):
    """The fitted persistence of an unmodelled acceleration (first-order Gauss-Markov of
    ``correlation_s``, or white where 0) acting on a vehicle hovering level, 100 s at 50 Hz."""
    rng = np.random.default_rng(seed)
    n, h = 5000, 0.02
    w = rng.normal(0.0, 1.0, (n, 3))
    if correlation_s:
        a = np.exp(-h / correlation_s)
        w = signal.lfilter([np.sqrt(1 - a * a)], [1.0, -a], w, axis=0)
    v = np.concatenate([np.zeros((1, 3)), np.cumsum(0.2 * w[:-1] * h, axis=0)])
    t = np.arange(n) * h
    model = _hover(np.zeros((10, 3)), model_only=True)
    zero = np.zeros(n)
    found = mm.fit_wind_change(model, t, v, (zero, zero, zero), np.full(n, 0.5), [np.arange(n)], 0.0,
                               np.random.default_rng(1))
    return np.array(found["persistence"])


def test_a_slowly_changing_wind_persists_and_a_white_one_does_not():
    assert np.all(_wind_change_persistence(20.0, 4) > 0.85)  # over 1 s: exp(-1 / 20) = 0.95
    assert np.all(np.abs(_wind_change_persistence(0.0, 5)) < 0.1)
