// L1 adaptive augmentation of FLC on one axis (not in the paper), after Hovakimyan and
// Cao, "L1 Adaptive Control Theory" (SIAM 2010), and Wu et al., "L1Quad" (2023): a state
// predictor of the velocity, the piecewise-constant adaptation law at the adaptation sample time
// Ts, and a low-pass filter C(s) = omega / (s + omega) on the compensation (laws.hpp). On top of
// the FLC baseline u_bl = k1 e1 + k2 e2 (eq. 3):
//   v = u_bl + r2' - u_ad,  u_ad = C(s) sigma_hat,
//   x2_hat' = v + sigma_hat - p (x2_hat - x2),  sigma_hat(i Ts) = -p / (e^{p Ts} - 1) x2_tilde.
// Choices where the literature is silent for this discrete, saturated axis:
//  - the predictor is propagated exactly over each step with the command actually applied (after
//    saturation), so sigma_hat estimates the disturbance, not the saturation, and nothing winds
//    up; it starts at the first measured velocity, sigma_hat and u_ad at d_hat(0);
//  - Ts unset adapts on every step with Ts = that step's dt; a set Ts adapts on the first step
//    at least Ts after the last adaptation;
//  - the filter is stepped exactly over dt with the newest sigma_hat as its input;
//  - sigma_hat and u_ad are kept inside [disturbance_estimate_min, disturbance_estimate_max].
//
// The filter's stability condition (Hovakimyan and Cao, Sec. 2.2, eq. 2.12 (the L1-norm
// condition)): with H(s) = (sI - Am)^-1 b the baseline's loop from a matched input to (e1, e2),
// Am = [0 1; -k1 -k2], and G(s) = H(s) (1 - C(s)), the reference system is stable when
//   ||G||_L1 L < 1,
// L the Lipschitz constant of the uncertainty sigma(t, x) in x (infinity norm; L = 0: sigma
// depends on time only, and the condition holds for every omega). ||G||_L1 = max over the two
// outputs of the integral of |g_i(t)| is computed (l1_filter_norm) from the impulse response of
// G, integrated by RK4 on a step of 1/100 of the fastest time scale over 30 of the slowest, |g|
// by trapezoids split at each sign change (relative error about 1e-5).
#pragma once

#include <algorithm>
#include <cmath>

#include "slflc/axis.hpp"
#include "slflc/laws.hpp"
#include "slflc/parameters.hpp"

namespace slflc {

inline constexpr double l1_rate_max = 1e3;  // filter bandwidth, predictor pole (1/s)

#define SLFLC_L1_PARAMETERS(P)                                                                 \
    P(double, k1, 0.0, gain_max, open_below, "1/s^2", "baseline position gain (eq. 3)", 1.0)    \
    P(double, k2, 0.0, gain_max, open_below, "1/s", "baseline velocity gain (eq. 3)", 1.0)      \
    P(double, adaptation_sample_time, 0.0, dt_max, open_below_or_unset, "s",                    \
      "Ts of the piecewise-constant adaptation (unset: every step)", unset)                    \
    P(double, filter_bandwidth, 0.0, l1_rate_max, open_below, "1/s",                            \
      "omega of C(s) = omega / (s + omega)", 2.0)                                             \
    P(double, predictor_pole, 0.0, l1_rate_max, open_below, "1/s",                              \
      "p: the state predictor's pole a_s = -p", 1.0)                                           \
    P(double, lipschitz, 0.0, value_max, closed, "1/s^2",                                       \
      "L of the uncertainty in the state, for the L1-norm condition", 0.0)                     \
    P(double, disturbance_estimate_initial, -value_max, value_max, closed, "m/s^2",             \
      "sigma_hat(0) = u_ad(0)", 0.0)                                                           \
    P(double, disturbance_estimate_min, -value_max, value_max, closed_or_unset, "m/s^2",        \
      "bound on sigma_hat and u_ad (unset: none)", unset)                                      \
    P(double, disturbance_estimate_max, -value_max, value_max, closed_or_unset, "m/s^2",        \
      "bound on sigma_hat and u_ad (unset: none)", unset)

struct L1Params {
    SLFLC_L1_PARAMETERS(SLFLC_PARAMETER_FIELD)
    AxisLimits limits{};
};
SLFLC_DECLARE_PARAMETERS(L1Params, "", SLFLC_L1_PARAMETERS)

// The integral of |g| over a step from g = a to g = b, g linear between (split where it crosses 0).
inline double abs_trapezoid(double a, double b, double h) noexcept {
    if ((a > 0.0 && b < 0.0) || (a < 0.0 && b > 0.0))
        return 0.5 * h * (a * a + b * b) / (std::fabs(a) + std::fabs(b));
    return 0.5 * h * (std::fabs(a) + std::fabs(b));
}

// ||G||_L1 for G(s) = [1; s] / (s^2 + k2 s + k1) * s / (s + omega), or NaN where its time scales
// are too far apart to integrate in at most 500 000 steps. The impulse response of G is the
// free response of x1' = x2, x2' = -k1 x1 - k2 x2 - f, f' = -omega f from (0, 1, omega).
inline double l1_filter_norm(double k1, double k2, double omega) noexcept {
    const double disc = k2 * k2 - 4.0 * k1;
    const double slow_pole = disc > 0.0 ? 2.0 * k1 / (k2 + std::sqrt(disc)) : 0.5 * k2;
    const double slowest = std::fmin(slow_pole, omega);
    const double fastest = std::fmax(std::fmax(omega, k2), std::sqrt(k1));
    const double horizon = 30.0 / slowest, h = 0.01 / fastest;
    if (!(horizon / h <= 500000.0)) return unset;
    const long steps = static_cast<long>(std::ceil(horizon / h));
    double x[3] = {0.0, 1.0, omega}, n1 = 0.0, n2 = 0.0;
    const auto rate = [&](const double s[3], double d[3]) {
        d[0] = s[1];
        d[1] = -k1 * s[0] - k2 * s[1] - s[2];
        d[2] = -omega * s[2];
    };
    for (long i = 0; i < steps; ++i) {
        double a[3], b[3], c[3], d[3], s[3];
        rate(x, a);
        for (int j = 0; j < 3; ++j) s[j] = x[j] + 0.5 * h * a[j];
        rate(s, b);
        for (int j = 0; j < 3; ++j) s[j] = x[j] + 0.5 * h * b[j];
        rate(s, c);
        for (int j = 0; j < 3; ++j) s[j] = x[j] + h * c[j];
        rate(s, d);
        const double x1 = x[0], x2 = x[1];
        for (int j = 0; j < 3; ++j) x[j] += h / 6.0 * (a[j] + 2.0 * b[j] + 2.0 * c[j] + d[j]);
        n1 += abs_trapezoid(x1, x[0], h);
        n2 += abs_trapezoid(x2, x[1], h);
    }
    return std::fmax(n1, n2);
}

inline ConfigCheck check(const L1Params& p) noexcept {
    if (auto c = check_parameters(p); !c) return c;
    if (auto c = require_bounds("disturbance_estimate_min", p.disturbance_estimate_min,
                                "disturbance_estimate_max", p.disturbance_estimate_max);
        !c)
        return c;
    if (auto c = check_limits(p.limits); !c) return c;
    if (p.lipschitz > 0.0) {
        const double norm = l1_filter_norm(p.k1, p.k2, p.filter_bandwidth);
        if (std::isnan(norm))
            return config_error("filter_bandwidth",
                                "too far from the baseline's time scales (k1 = %g, k2 = %g) to "
                                "check the L1-norm condition (got %g)",
                                p.k1, p.k2, p.filter_bandwidth);
        if (!(norm * p.lipschitz < 1.0))
            return config_error("filter_bandwidth",
                                "fails the L1-norm condition ||G||_L1 L < 1: ||G||_L1 = %g, "
                                "L = %g (got %g)",
                                norm, p.lipschitz, p.filter_bandwidth);
    }
    return {};
}

struct L1State {
    double x2_hat = 0.0;      // the predicted velocity
    double sigma_hat = 0.0;   // the adaptive estimate
    double compensation = 0.0;  // u_ad = C(s) sigma_hat
    double since_adaptation = 0.0;  // s
    bool started = false;
};

class L1Axis : public AxisBase<L1Axis, L1Params, L1State> {
public:
    static constexpr LawName law{"l1", "L1", false, "tab:brown"};

    static L1State initial_state(const L1Params& p) noexcept {
        return {0.0, p.disturbance_estimate_initial, p.disturbance_estimate_initial, 0.0, false};
    }

    bool advance(const AxisMeasurement& m, const AxisOutput&, AxisOutput& out, double dt) noexcept {
        const L1Params& p = params_;
        L1State& s = state_;
        const double lo = p.disturbance_estimate_min, hi = p.disturbance_estimate_max;
        if (!s.started) {
            s.x2_hat = m.velocity;
            s.started = true;
        } else {
            s.since_adaptation += dt;
            const bool every_step = std::isnan(p.adaptation_sample_time);
            if (every_step || s.since_adaptation >= p.adaptation_sample_time * (1.0 - 1e-9)) {
                // the time since the last adaptation, at least the step: a sample time shorter
                // than the controller's step adapts every step
                const double ts = every_step ? dt : std::max(p.adaptation_sample_time, s.since_adaptation);
                s.sigma_hat = clamp_to(l1_adaptation(s.x2_hat - m.velocity, p.predictor_pole, ts),
                                       lo, hi);
                s.since_adaptation = 0.0;
            }
            s.compensation =
                clamp_to(low_pass_step(s.compensation, s.sigma_hat, p.filter_bandwidth, dt), lo, hi);
        }
        finish_step(flc_feedback(p.k1, p.k2, out.e1, out.e2) - s.compensation, p.limits, out,
                    counters_);
        s.x2_hat = l1_predictor_step(s.x2_hat, m.velocity, out.command, s.sigma_hat,
                                     p.predictor_pole, dt);
        return in_state_range(s.x2_hat) && in_state_range(s.sigma_hat) &&
               in_state_range(s.compensation) && in_state_range(s.since_adaptation);
    }

    double k1() const noexcept { return params_.k1; }
    double k2() const noexcept { return params_.k2; }
    double disturbance_estimate() const noexcept { return state_.compensation; }
    double sigma_hat() const noexcept { return state_.sigma_hat; }
};

}  // namespace slflc
