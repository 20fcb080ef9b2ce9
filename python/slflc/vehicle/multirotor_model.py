"""The model a real multirotor needs, fitted to a flight table's airborne samples.

- **Attitude response, per axis (roll, pitch):** the attitude follows the command through a
  total delay ``d`` and a first-order lag ``tau``, with a constant bias ``b``
  (a trim or a sensor offset) and a gain ``K``: ``tau y' = K c(t - d) + b - y``. (``K`` comes
  out below 1 on these logs: in hover the command partly answers disturbances the attitude
  already shows; a unit gain predicts the held-out attitude worse.) It is fitted as the log's own
  samples show it, by simulating the exact discretisation of that equation for a command linear
  between samples (first-order hold: no half-sample error at 10 Hz) on the log's time base and
  choosing ``d``, ``tau`` on a grid (5 ms, 10 ms) with ``K``, ``b`` by least squares at each.
  ``d + tau`` is the total lag from the command to the attitude (not relative to any simulator).
  The disturbance, what the attitude shows but the command does not (gusts, the loop's own
  corrections), is first-order Gauss-Markov with a correlation time fitted on the training
  part's residuals (:func:`disturbance_time`): seen at a window's start, it decays over the
  window by that time.
- **Thrust, drag and wind:** Newton along the body z axis of the measured attitude (in each
  velocity's estimator's frame: :func:`thrust_direction`), integrated
  over windows of :data:`HORIZON_S` (the EKF's velocity is low-pass, so differences of single
  samples are mostly noise): ``dv = integral of (k u (1 - r t) b3 - g e_z - c (v - w))`` with
  ``u`` the collective command, ``k = g / hover_thrust``, ``r`` the battery's thrust loss per
  minute, ``c`` the linear drag per unit mass and ``w`` a constant horizontal wind, so that the
  wind is not absorbed into drag: linear least squares in ``k, k r, c, c w_x, c w_y``.
- **The wind that changes slowly** (:func:`fit_wind_change`): what thrust, drag and the constant
  wind leave unexplained over a window persists into the next by a factor fitted on the
  training part; a prediction adds it times the residual of the window before (the velocity
  measured up to the window's start, as the velocity at its start is).
- **The estimate's noise:** from Welch's spectrum of the velocity's one-sample residual from that
  model (:func:`estimate_noise`): its standard deviation, and its bandwidth where it is not
  white (an EKF's velocity noise is low-pass; a simulated vehicle's is white).
- **Uncertainty:** a block bootstrap (10 s blocks) of every fit, reported as the standard
  deviation over :data:`BOOTSTRAP` resamples.

The mass is an input (``--mass``): motion and commands give thrust and drag per unit mass only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import integrate, signal

from slflc import _core

GRAVITY = _core.standard_gravity
HORIZON_S = 1.0
SATURATED = 0.95  # a collective command at or above it: the mixer clips, the thrust is unknown
BLOCK_S = 10.0
BOOTSTRAP = 200
DELAYS = np.arange(0.0, 0.4001, 0.005)
LAGS = np.concatenate([np.arange(0.01, 0.2, 0.01), np.arange(0.2, 0.61, 0.02)])
SETTLE_S = 2.0  # of each simulated stretch left out of the attitude fit (its start-up)


@dataclass
class AttitudeAxis:
    delay: float
    time_constant: float
    gain: float
    bias: float
    total_lag: float
    delay_std: float
    time_constant_std: float
    total_lag_std: float
    gain_std: float
    bias_std: float
    train_vaf: float
    #: s: the correlation time of the attitude's disturbance (what the attitude shows but the
    #: command does not), from the training part (:func:`disturbance_time`)
    disturbance_time: float = math.nan


@dataclass
class ThrustDragWind:
    hover_thrust: float
    thrust_loss_per_minute: float
    drag_per_mass: float            # horizontal, 1/s
    wind_x: float                   # m/s, core frame
    wind_y: float
    horizontal_thrust_ratio: float  # horizontal acceleration per unit thrust tilt, over the vertical's
    vertical_drag_per_mass: float   # 1/s
    thrust_offset: float            # T/(m g) at zero command: the thrust curve's intercept
    hover_thrust_std: float
    thrust_loss_per_minute_std: float
    drag_per_mass_std: float
    wind_x_std: float
    wind_y_std: float
    horizontal_thrust_ratio_std: float
    vertical_drag_per_mass_std: float
    thrust_offset_std: float
    samples: int


@dataclass
class EstimateNoise:
    velocity_noise: float   # m/s, the noise's standard deviation above NOISE_FLOOR_HZ
    bandwidth_hz: float     # where its spectrum falls to half of its low-frequency level
    nyquist_hz: float


def _blocks(t, pieces, block_s=BLOCK_S):
    """Block index of each sample of the concatenated pieces (10 s blocks within each piece)."""
    out, offset = [], 0
    for p in pieces:
        tt = t[p] - t[p][0]
        out.append(offset + (tt // block_s).astype(int))
        offset = out[-1].max() + 1
    return np.concatenate(out), offset


def first_order_filter(h: float, tau: float):
    """(b, a) of the exact discretisation of tau y' = u - y at step h for u linear between samples."""
    a = math.exp(-h / tau)
    beta = 1.0 - tau * (1.0 - a) / h
    return np.array([beta, 1.0 - a - beta]), np.array([1.0, -a])


def respond(t, command, delay, tau):
    """The unit-gain response of the delayed command on ``t`` (a uniform-ish time base), started
    at rest at the command's first value."""
    h = float(np.median(np.diff(t)))
    u = np.interp(t - delay, t, command)
    b, a = first_order_filter(h, tau)
    zi = signal.lfilter_zi(b, a) * u[0]
    return signal.lfilter(b, a, u, zi=zi)[0]


def _attitude_stats(t, command, measured, pieces, block):
    """Per grid point and block: sums for the least squares of y = K s + b."""
    nb = block.max() + 1
    stats = np.zeros((len(DELAYS), len(LAGS), nb, 6))
    y_parts = [measured[p] for p in pieces]
    keep = np.concatenate([(t[p] - t[p][0]) >= SETTLE_S for p in pieces])
    y = np.concatenate(y_parts)[keep]
    blk = block[keep]
    for i, d in enumerate(DELAYS):
        for j, tau in enumerate(LAGS):
            s = np.concatenate([respond(t[p], command[p], d, tau) for p in pieces])[keep]
            for k, col in enumerate((s * s, s, np.ones_like(s), s * y, y, y * y)):
                stats[i, j, :, k] = np.bincount(blk, col, minlength=nb)
    return stats


def _solve(stats):
    """K, b and the squared error of y = K s + b from summed sums (..., 6)."""
    ss, s1, n, sy, y1, yy = (stats[..., k] for k in range(6))
    det = ss * n - s1 * s1
    det = np.where(np.abs(det) > 1e-12, det, np.nan)
    K = (sy * n - s1 * y1) / det
    b = (ss * y1 - s1 * sy) / det
    sse = yy - K * sy - b * y1
    return K, b, sse, n


def fit_attitude_axis(t, command, measured, pieces, rng) -> AttitudeAxis:
    block, nb = _blocks(t, pieces)
    stats = _attitude_stats(t, command, measured, pieces, block)

    def best(weights):
        K, b, sse, n = _solve(np.tensordot(stats, weights, axes=([2], [0])))
        sse = np.where(np.isfinite(sse), sse, np.inf)
        i, j = np.unravel_index(int(np.argmin(sse)), sse.shape)
        return i, j, K[i, j], b[i, j], sse[i, j], n[i, j]

    i, j, K, b, sse, n = best(np.ones(nb))
    total = stats.sum(axis=2)[i, j]
    var_y = total[5] / total[2] - (total[4] / total[2]) ** 2
    boots = []
    for _ in range(BOOTSTRAP):
        w = np.bincount(rng.integers(0, nb, nb), minlength=nb).astype(float)
        bi, bj, bK, bb, *_ = best(w)
        boots.append((DELAYS[bi], LAGS[bj], bK, bb))
    boots = np.array(boots)
    residual = [measured[p] - (K * respond(t[p], command[p], DELAYS[i], LAGS[j]) + b) for p in pieces]
    return AttitudeAxis(delay=float(DELAYS[i]), time_constant=float(LAGS[j]), gain=float(K), bias=float(b), total_lag=float(DELAYS[i] + LAGS[j]),
                        delay_std=float(boots[:, 0].std()), time_constant_std=float(boots[:, 1].std()),
                        total_lag_std=float((boots[:, 0] + boots[:, 1]).std()),
                        gain_std=float(boots[:, 2].std()), bias_std=float(boots[:, 3].std()),
                        train_vaf=float(1.0 - sse / n / var_y) if var_y > 0 else math.nan,
                        disturbance_time=disturbance_time([t[p] for p in pieces], residual))


DISTURBANCE_LAGS_S = 2.0  # the autocorrelation fitted over lags up to it
DISTURBANCE_TIMES = np.arange(0.02, 5.0, 0.01)


def disturbance_time(times, residuals) -> float:
    """The correlation time of the attitude's disturbance: exp(-lag / T) fitted (least squares,
    lags up to :data:`DISTURBANCE_LAGS_S`) to the autocorrelation of the residuals of the
    attitude model (after each piece's first :data:`SETTLE_S`), pooled over the pieces. The
    disturbance as a first-order Gauss-Markov process: its conditional mean a time s after it
    was seen is exp(-s / T) of it."""
    parts = [r[(tt - tt[0]) >= SETTLE_S] for tt, r in zip(times, residuals)]
    parts = [r for r in parts if len(r) > 2]
    if not parts:
        return math.nan
    mean = np.concatenate(parts).mean()  # pooled: a piece's own mean would take its slow part
    parts = [r - mean for r in parts]
    h = float(np.median(np.concatenate([np.diff(tt) for tt in times])))
    ks = np.arange(1, int(DISTURBANCE_LAGS_S / h) + 1)
    variance = sum(np.sum(r * r) for r in parts) / sum(len(r) for r in parts)
    if not variance > 0:
        return math.nan
    pairs = np.array([sum(len(r) - k for r in parts if len(r) > k) for k in ks])
    rho = np.array([sum(np.sum(r[:-k] * r[k:]) for r in parts if len(r) > k) for k in ks]) / np.maximum(pairs, 1) / variance
    err = ((rho[None, :] - np.exp(-ks[None, :] * h / DISTURBANCE_TIMES[:, None])) ** 2).sum(axis=1)
    return float(DISTURBANCE_TIMES[int(np.argmin(err))])


def body_z(roll, pitch, yaw):
    """World components of the body z axis for R = Rz(yaw) Ry(pitch) Rx(roll) (core frame)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.stack([cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr], axis=-1)


def thrust_direction(attitude):
    """The thrust's axis (body z) in the velocity's frames, (N, 3): of (roll, pitch, yaw), the
    attitude of the estimator that gave the horizontal velocity; where ``attitude`` also holds
    (roll_z, pitch_z), the vertical component is that attitude's (the vertical velocity is
    another estimator's, in its own frame: an ArduCopter 3.3 flown on its inertial nav)."""
    b3 = body_z(*attitude[:3])
    if len(attitude) == 5:
        b3 = b3.copy()
        b3[..., 2] = np.cos(attitude[3]) * np.cos(attitude[4])
    return b3


def _cumulative(t, x):
    """Trapezoidal running integral of x (N, ...) over t."""
    dt = np.diff(t).reshape((-1,) + (1,) * (x.ndim - 1))
    return np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(0.5 * dt * (x[1:] + x[:-1]), axis=0)])


def windows(t, horizon=HORIZON_S, u=None):
    """(start, end) index pairs of windows of ``horizon`` s on ``t`` (every start that fits),
    without those where the collective command ``u`` reaches :data:`SATURATED`."""
    end = np.searchsorted(t, t + horizon - 1e-6)
    start = np.flatnonzero(end < len(t))
    end = end[start]
    if u is not None:
        sat = np.concatenate([[0], np.cumsum(np.asarray(u) >= SATURATED)])
        ok = sat[end + 1] - sat[start] == 0
        start, end = start[ok], end[ok]
    return start, end


PARAMS = ("k", "k_r", "c_z", "k_h", "c", "c_wx", "c_wy", "k_0")


def _thrust_rows(t, v, attitude, u, t0):
    """Per window: regressors (3 axes x PARAMS) and the right-hand side dv + g H e_z."""
    b3 = thrust_direction(attitude)
    minutes = (t - t0) / 60.0
    I_ub3 = _cumulative(t, u[:, None] * b3)
    I_tub3 = _cumulative(t, (minutes * u)[:, None] * b3)
    I_v = _cumulative(t, v)
    I_b3 = _cumulative(t, b3[:, 2])
    s, e = windows(t, u=u)
    H = t[e] - t[s]
    rows, rhs = [], []
    for axis in range(3):
        X = np.zeros((len(s), len(PARAMS)))
        if axis == 2:  # vertical: thrust with the battery's loss, vertical drag
            X[:, 0] = I_ub3[e, 2] - I_ub3[s, 2]
            X[:, 1] = -(I_tub3[e, 2] - I_tub3[s, 2])
            X[:, 2] = -(I_v[e, 2] - I_v[s, 2])
            X[:, 7] = I_b3[e] - I_b3[s]
        else:  # horizontal: the thrust's tilt, drag through the constant wind
            X[:, 3] = I_ub3[e, axis] - I_ub3[s, axis]
            X[:, 4] = -(I_v[e, axis] - I_v[s, axis])
            X[:, 5 + axis] = H
        rows.append(X)
        rhs.append(v[e, axis] - v[s, axis] + (GRAVITY * H if axis == 2 else 0.0))
    return rows, rhs, s


def _thrust_params(theta):
    k, kr, cz, kh, c, cwx, cwy, k0 = theta
    wind = (cwx / c, cwy / c) if c > 1e-3 else (0.0, 0.0)
    hover = (GRAVITY - k0) / k
    return (hover, kr / k, c, wind[0], wind[1], kh / k, cz, k0 / GRAVITY)


def fit_thrust_drag_wind(t, v, attitude, u, pieces, t0, rng) -> ThrustDragWind:
    count = 0
    Xs, ys, bl = [], [], []
    block, nb = _blocks(t, pieces)
    per_piece = np.split(block, np.cumsum([len(p) for p in pieces])[:-1])
    for p, pb in zip(pieces, per_piece):
        rows, rhs, s = _thrust_rows(t[p], v[p], tuple(a[p] for a in attitude), u[p], t0)
        for X, y in zip(rows, rhs):
            Xs.append(X), ys.append(y), bl.append(pb[s])
        count += len(s)
    X, y, bl = np.concatenate(Xs), np.concatenate(ys), np.concatenate(bl)
    ok = np.all(np.isfinite(X), axis=1) & np.isfinite(y)
    X, y, bl = X[ok], y[ok], bl[ok]
    n = len(PARAMS)
    XtX = np.zeros((nb, n, n))
    Xty = np.zeros((nb, n))
    for k in range(nb):
        m = bl == k
        XtX[k], Xty[k] = X[m].T @ X[m], X[m].T @ y[m]

    def solve(w):
        A = np.tensordot(w, XtX, axes=1)
        return np.linalg.lstsq(A, np.tensordot(w, Xty, axes=1), rcond=None)[0]

    theta = solve(np.ones(nb))
    boots = np.array([_thrust_params(solve(np.bincount(rng.integers(0, nb, nb), minlength=nb).astype(float)))
                      for _ in range(BOOTSTRAP)])
    sd = boots.std(axis=0)
    return ThrustDragWind(*map(float, _thrust_params(theta)), *map(float, sd), samples=int(count))


def acceleration(td: ThrustDragWind, u, b3, v, minutes):
    """World acceleration (N x 3) of the fitted thrust, drag and wind model."""
    k = GRAVITY * (1.0 - td.thrust_offset) / td.hover_thrust
    thrust = k * u * (1.0 - td.thrust_loss_per_minute * minutes) + GRAVITY * td.thrust_offset
    b3 = np.asarray(b3, float)
    acc = np.empty(np.broadcast_shapes(b3.shape, np.shape(v)))
    acc[..., 0] = td.horizontal_thrust_ratio * k * u * b3[..., 0] - td.drag_per_mass * (v[..., 0] - td.wind_x)
    acc[..., 1] = td.horizontal_thrust_ratio * k * u * b3[..., 1] - td.drag_per_mass * (v[..., 1] - td.wind_y)
    acc[..., 2] = thrust * b3[..., 2] - td.vertical_drag_per_mass * v[..., 2] - GRAVITY
    return acc


def predict_velocity_change(td, t, v, attitude_windows, u, t0, s, e):
    """dv over each window (s, e) from the velocity at its start, integrating the thrust, drag
    and wind model (explicit Euler on the log's samples) along ``attitude_windows(k0, k1)``:
    a function giving (roll, pitch, yaw) over samples k0..k1 inclusive."""
    out = np.zeros((len(s), 3))
    for n, (a, b) in enumerate(zip(s, e)):
        b3 = thrust_direction(attitude_windows(a, b))
        vel = v[a].copy()
        for i in range(b - a):
            kk = a + i
            acc = acceleration(td, u[kk], b3[i], vel, (t[kk] - t0) / 60.0)
            vel = vel + (t[kk + 1] - t[kk]) * acc
        out[n] = vel - v[a]
    return out


def preceding(t, s, u=None, horizon=HORIZON_S):
    """For each window start s[i]: the start of the stretch of ``horizon`` that ends there, and
    whether there is one (within ``t``, its collective command below :data:`SATURATED`)."""
    j = np.searchsorted(t, t[s] - horizon + 1e-6)
    ok = (j < s) & (t[s] - t[j] >= 0.9 * horizon)
    if u is not None:
        sat = np.concatenate([[0], np.cumsum(np.asarray(u) >= SATURATED)])
        ok &= sat[s + 1] - sat[j] == 0
    return j, ok


def fit_wind_change(td: ThrustDragWind, t, v, attitude, u, pieces, t0, rng) -> dict:
    """The wind that changes slowly, as what the thrust, drag and constant wind leave
    unexplained: the velocity change's residual (measured attitude) over the :data:`HORIZON_S`
    before a window carries on over the window by the factor ``persistence`` per axis (a
    Gauss-Markov disturbance; least squares of each window's residual on the one before it,
    pooled over the training pieces; its block-bootstrap spread)."""
    prev, nxt, blk = [], [], []
    block, nb = _blocks(t, pieces)
    per_piece = np.split(block, np.cumsum([len(p) for p in pieces])[:-1])
    for p, pb in zip(pieces, per_piece):
        s, e = windows(t[p], u=u[p])
        measured = lambda a, b, p=p: tuple(x[p][a:b + 1] for x in attitude)  # noqa: E731
        j, ok = preceding(t[p], s, u[p])
        s, e, j = s[ok], e[ok], j[ok]
        r = window_residuals(td, t[p], v[p], measured, u[p], t0, s, e)
        r0 = window_residuals(td, t[p], v[p], measured, u[p], t0, j, s)
        fine = np.all(np.isfinite(r), axis=1) & np.all(np.isfinite(r0), axis=1)
        prev.append(r0[fine]), nxt.append(r[fine]), blk.append(pb[s[fine]])
    prev, nxt, blk = (np.concatenate(x) for x in (prev, nxt, blk))
    ab = np.stack([np.bincount(blk, prev[:, i] * nxt[:, i], minlength=nb) for i in range(3)], axis=1)
    aa = np.stack([np.bincount(blk, prev[:, i] ** 2, minlength=nb) for i in range(3)], axis=1)
    rho = lambda w: (w @ ab) / np.maximum(w @ aa, 1e-12)  # noqa: E731
    boots = np.array([rho(np.bincount(rng.integers(0, nb, nb), minlength=nb).astype(float)) for _ in range(BOOTSTRAP)])
    return {"persistence": [float(x) for x in rho(np.ones(nb))], "persistence_std": [float(x) for x in boots.std(axis=0)],
            "horizon_s": HORIZON_S, "pairs": int(len(nxt))}


def window_residuals(td, t, v, attitude_windows, u, t0, s, e):
    """The velocity change over each window (s, e) less the model's (:func:`predict_velocity_change`)."""
    return (v[e] - v[s]) - predict_velocity_change(td, t, v, attitude_windows, u, t0, s, e)


NOISE_FLOOR_HZ = 0.5  # below it the residual is the model's error more than the estimate's noise
#: white noise n makes the one-sample residual's spectrum rise as sin^2(pi f h) to Nyquist
#: (S_r = (2 sin(pi f h))^2 S_n); a low-pass noise's is flat or falls there. The noise is white
#: where S_r's level over the top quarter of the band, against its level at 0.2-0.3 of Nyquist,
#: is at least this part of white noise's ratio (6.4): 1.0 on slflc's simulated vehicle, 0.01-0.1
#: on the EKF velocities of the ArduCopter logs
WHITE_RATIO = 0.5


def estimate_noise(t, v, attitude, u, model: ThrustDragWind, t0) -> EstimateNoise:
    """The estimate's velocity noise from the spectrum of the velocity's one-sample residual
    from the model, r[k] = n[k+1] - n[k] + (model error): the noise's spectrum is
    S_n(f) = S_r(f) / (2 sin(pi f h))^2 (Welch, averaged over the axes), integrated from
    :data:`NOISE_FLOOR_HZ` to Nyquist. Its bandwidth: Nyquist where the noise is white
    (:data:`WHITE_RATIO`), else where S_n falls to half of its level at the floor (an EKF's
    velocity noise is low-pass: a bandwidth well below Nyquist)."""
    h = float(np.median(np.diff(t)))
    acc = acceleration(model, u, thrust_direction(attitude), v, (t - t0) / 60.0)
    resid = np.diff(v, axis=0) - h * acc[:-1]
    resid = resid[np.all(np.isfinite(resid), axis=1)]
    f, p = signal.welch(resid, fs=1.0 / h, axis=0, nperseg=min(512, len(resid)))
    p = p.mean(axis=1)
    white = _looks_white(f, p, h)
    keep = f >= NOISE_FLOOR_HZ
    f, p = f[keep], p[keep] / (2.0 * np.sin(np.pi * f[keep] * h)) ** 2
    variance = float(integrate.trapezoid(p, f)) if len(f) > 1 else math.nan
    below = np.flatnonzero(p < 0.5 * p[0]) if len(p) else np.array([], int)
    bandwidth = float(f[below[0]]) if below.size and not white else float(0.5 / h)
    return EstimateNoise(float(np.sqrt(variance)), bandwidth, float(0.5 / h))


def _looks_white(f, p_resid, h) -> bool:
    """Whether the residual's spectrum ``p_resid`` rises to Nyquist as white noise's does."""
    nyquist = 0.5 / h
    top, mid = f >= 0.75 * nyquist, (f >= 0.2 * nyquist) & (f <= 0.3 * nyquist)
    if not top.any() or not mid.any() or not np.mean(p_resid[mid]) > 0:
        return False
    rise = lambda m: np.mean(np.sin(np.pi * f[m] * h) ** 2)  # noqa: E731
    return bool(np.mean(p_resid[top]) / np.mean(p_resid[mid]) >= WHITE_RATIO * rise(top) / rise(mid))


def as_dict(x):
    return asdict(x)
