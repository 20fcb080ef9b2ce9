// The PID that SL-FLC is when its gains are frozen (not in the paper): the baseline that tells what
// SL-FLC's learning adds. Its gains are not tuned: they are eq. 29's b2, b1, b3 at SL-FLC's
// initial gains k(0), computed by the core's stability_coefficients() from SL-FLC's own
// parameters (k1_des, k2_des, k1(0), k2(0), alpha_d, d_hat(0)):
//   kp = b2 = k1 + alpha_d k2_des,  kd = b1 = k2 + alpha_d,  ki = b3 = alpha_d k1_des.
// In continuous time u_b = kp e1 + kd e2 + ki integral(e1) - d_hat(0) (+ the constant that makes
// it start at -d_hat(0)). Discretely it is realised as u_b = k1 e1 + k2 e2 + q with
// q' = (kd - k2) e2' + (kp - k1) e2 + ki e1 (pid_increment_rate, laws.hpp), q(0) = -d_hat(0),
// stepped by forward Euler at dt from the same e2' estimate SL-FLC uses and on the same steps
// (none on the first, which has no derivative). So with SL-FLC's gain learning off
// (alpha1 = alpha2 = 0) the two give the same commands, up to rounding.
//
// The same anti-windup and limits as SL-FLC's d_hat: q is frozen on a step that would push an
// already saturated command further into its limit, and -q is kept inside SL-FLC's
// [disturbance_estimate_min, disturbance_estimate_max]. (SL-FLC's leakage and projection of
// d_hat are learning modifications, not part of the PID.)
#pragma once

#include "slflc/axis.hpp"
#include "slflc/laws.hpp"
#include "slflc/parameters.hpp"
#include "slflc/slflc_axis.hpp"
#include "slflc/stability.hpp"

namespace slflc {

#define SLFLC_PID_EQUIVALENT_PARAMETERS(P)                                                     \
    P(double, k1_des, 0.0, gain_max, open_below, "1/s^2", "SL-FLC's desired k1 (eq. 12)", 1.0) \
    P(double, k2_des, 0.0, gain_max, open_below, "1/s", "SL-FLC's desired k2 (eq. 12)", 1.0)   \
    P(double, k1_initial, 0.0, gain_max, open_below, "1/s^2", "SL-FLC's k1(0)", 1.0)           \
    P(double, k2_initial, 0.0, gain_max, open_below, "1/s", "SL-FLC's k2(0)", 1.0)             \
    P(double, alpha_d, 0.0, learning_rate_max, closed, "", "SL-FLC's alpha_d (eq. 19)", 0.0)   \
    P(double, disturbance_estimate_initial, -value_max, value_max, closed, "m/s^2",            \
      "SL-FLC's d_hat(0): the PID's initial offset", 0.0)                                      \
    P(double, disturbance_estimate_min, -value_max, value_max, closed_or_unset, "m/s^2",       \
      "bound on the equivalent d_hat = -q", unset)                                             \
    P(double, disturbance_estimate_max, -value_max, value_max, closed_or_unset, "m/s^2",       \
      "bound on the equivalent d_hat = -q", unset)

struct PidEquivalentParams {
    SLFLC_PID_EQUIVALENT_PARAMETERS(SLFLC_PARAMETER_FIELD)
    AxisLimits limits{};
};
SLFLC_DECLARE_PARAMETERS(PidEquivalentParams, "", SLFLC_PID_EQUIVALENT_PARAMETERS)

// The equivalent PID of SL-FLC's parameters `s` (its gains, d_hat(0), d_hat's bounds, limits).
inline PidEquivalentParams pid_equivalent_of(const SlflcParams& s) noexcept {
    PidEquivalentParams p;
    p.k1_des = s.k1_des;
    p.k2_des = s.k2_des;
    p.k1_initial = s.k1_initial;
    p.k2_initial = s.k2_initial;
    p.alpha_d = s.alpha_d;
    p.disturbance_estimate_initial = s.disturbance_estimate_initial;
    p.disturbance_estimate_min = s.disturbance_estimate_min;
    p.disturbance_estimate_max = s.disturbance_estimate_max;
    p.limits = s.limits;
    return p;
}

// The PID's gains: eq. 29 at k(0), from the one function that computes them.
inline StabilityCoefficients pid_gains(const PidEquivalentParams& p) noexcept {
    return stability_coefficients(p.k1_initial, p.k2_initial, p.k1_des, p.k2_des, p.alpha_d);
}

inline ConfigCheck check(const PidEquivalentParams& p) noexcept {
    if (auto c = check_parameters(p); !c) return c;
    if (auto c = require_bounds("disturbance_estimate_min", p.disturbance_estimate_min,
                                "disturbance_estimate_max", p.disturbance_estimate_max);
        !c)
        return c;
    if (is_set(p.disturbance_estimate_min) &&
        !(p.disturbance_estimate_initial >= p.disturbance_estimate_min))
        return config_error("disturbance_estimate_min",
                            "must not exceed disturbance_estimate_initial = %g (got %g)",
                            p.disturbance_estimate_initial, p.disturbance_estimate_min);
    if (is_set(p.disturbance_estimate_max) &&
        !(p.disturbance_estimate_initial <= p.disturbance_estimate_max))
        return config_error("disturbance_estimate_max",
                            "must not be below disturbance_estimate_initial = %g (got %g)",
                            p.disturbance_estimate_initial, p.disturbance_estimate_max);
    if (auto c = check_limits(p.limits); !c) return c;
    // the loop is s^3 + kd s^2 + kp s + ki (eq. 29): the same Routh-Hurwitz check as SL-FLC's
    if (p.alpha_d > 0.0) {
        const StabilityVerdict v =
            stability_verdict(p.k1_initial, p.k2_initial, p.k1_des, p.k2_des, p.alpha_d);
        if (v != StabilityVerdict::stable) {
            const StabilityCoefficients b = pid_gains(p);
            return config_error("alpha_d", "%s: b1 b2 = %g, b3 = %g", describe(v), b.b1 * b.b2,
                                b.b3);
        }
    }
    return {};
}

struct PidEquivalentState {
    double q = 0.0;  // the accumulated part of u_b (-q plays SL-FLC's d_hat)
};

class PidEquivalentAxis : public AxisBase<PidEquivalentAxis, PidEquivalentParams,
                                          PidEquivalentState> {
public:
    static constexpr LawName law{"pid_equivalent", "PID-equivalent", false, "tab:orange"};

    static PidEquivalentState initial_state(const PidEquivalentParams& p) noexcept {
        return {-p.disturbance_estimate_initial};
    }

    bool advance(const AxisMeasurement&, const AxisOutput& previous, AxisOutput& out, double dt) noexcept {
        const PidEquivalentParams& p = params_;
        double& q = state_.q;
        if (acceleration_.valid()) {
            const StabilityCoefficients b = pid_gains(p);
            const double delta = dt * pid_increment_rate(b.b1, b.b2, b.b3, p.k1_initial,
                                                         p.k2_initial, out.e1, out.e2,
                                                         out.e2_dot);
            if (!winds_up(previous, delta, +1.0))
                q = clamp_to(q + delta, negated(p.disturbance_estimate_max),
                             negated(p.disturbance_estimate_min));
        }
        finish_step(pid_feedback(p.k1_initial, p.k2_initial, out.e1, out.e2, q), p.limits, out,
                    counters_);
        return in_state_range(q);
    }

    // As SL-FLC's: k(0) act on e directly, -q is the equivalent d_hat.
    double k1() const noexcept { return params_.k1_initial; }
    double k2() const noexcept { return params_.k2_initial; }
    double disturbance_estimate() const noexcept { return -state_.q; }
    StabilityCoefficients gains() const noexcept { return pid_gains(params_); }

private:
    static double negated(double bound) noexcept { return is_set(bound) ? -bound : unset; }
};

}  // namespace slflc
