// Simple-learning FLC of one axis (Section III, eqs. 10-19), discretised at the controller's
// sample time dt by forward Euler.
//
// Each step:
//   1. errors e1 = r1 - x1, e2 = r2 - x2 and e2' = r2' - x2', where x2' is the measured
//      acceleration when given, else a (filtered) backward difference of measured velocity;
//   2. c = e2' + k2_des e2 + k1_des e1 (eq. 12) -- from raw errors;
//   3. k_i += dt alpha_i c e_i (eq. 17), with e_i replaced by 0 inside its dead zone
//      (Remark 6); d_hat += dt (-alpha_d c) (eq. 19), always; optional bounds on both;
//   4. u_b = k e - d_hat (eq. 10), v = u_b + r2' (eq. 4), saturated.
// The update uses the x2' produced by the previous step's gains, so the gradient is taken with
// respect to the gains that caused it; the new gains act at once. On the very first step no
// derivative exists yet and nothing is learnt.
// d_hat is frozen on a step that would push an already saturated command further into its
// limit (conditional-integration anti-windup of the estimate).
#pragma once

#include <algorithm>

#include "slflc/axis.hpp"
#include "slflc/laws.hpp"
#include "slflc/parameters.hpp"
#include "slflc/stability.hpp"

namespace slflc {

inline constexpr double leakage_max = 100.0;         // gain_leakage, disturbance_leakage (1/s)
inline constexpr double e_modification_max = 1000.0;  // e_modification

// Robust modifications (none by default, as in the paper): sigma-modification of the gains toward
// k(0) and of d_hat toward d_hat(0), e-modification of the gains, and smooth projection onto the
// bounds over a boundary layer of projection_width of each [min, max] (0: the bounds clamp).
#define SLFLC_SLFLC_PARAMETERS(P)                                                             \
    P(double, k1_des, 0.0, gain_max, open_below, "1/s^2", "desired k1 of eq. 12", 1.0)        \
    P(double, k2_des, 0.0, gain_max, open_below, "1/s", "desired k2 of eq. 12", 1.0)          \
    P(double, k1_initial, 0.0, gain_max, open_below, "1/s^2", "k1(0)", 1.0)                   \
    P(double, k2_initial, 0.0, gain_max, open_below, "1/s", "k2(0)", 1.0)                     \
    P(double, disturbance_estimate_initial, -value_max, value_max, closed, "m/s^2", "d_hat(0)", \
      0.0)                                                                                   \
    P(double, alpha1, 0.0, learning_rate_max, closed, "", "learning rate of k1 (eq. 17)", 0.0) \
    P(double, alpha2, 0.0, learning_rate_max, closed, "", "learning rate of k2 (eq. 17)", 0.0) \
    P(double, alpha_d, 0.0, learning_rate_max, closed, "", "learning rate of d_hat (eq. 19)", 0.0) \
    P(double, dead_zone_e1, 0.0, value_max, closed, "m", "|e1| below this does not drive k1 (Remark 6)", \
      0.0)                                                                                   \
    P(double, dead_zone_e2, 0.0, value_max, closed, "m/s", "|e2| below this does not drive k2", 0.0) \
    P(double, k1_min, -value_max, value_max, closed_or_unset, "1/s^2", "bound on k1", unset)  \
    P(double, k1_max, -value_max, value_max, closed_or_unset, "1/s^2", "bound on k1", unset)  \
    P(double, k2_min, -value_max, value_max, closed_or_unset, "1/s", "bound on k2", unset)    \
    P(double, k2_max, -value_max, value_max, closed_or_unset, "1/s", "bound on k2", unset)    \
    P(double, disturbance_estimate_min, -value_max, value_max, closed_or_unset, "m/s^2",      \
      "bound on d_hat", unset)                                                               \
    P(double, disturbance_estimate_max, -value_max, value_max, closed_or_unset, "m/s^2",      \
      "bound on d_hat", unset)                                                               \
    P(double, gain_leakage, 0.0, leakage_max, closed, "1/s", "sigma-modification of k1, k2", 0.0) \
    P(double, e_modification, 0.0, e_modification_max, closed, "", "e-modification of k1, k2", 0.0) \
    P(double, disturbance_leakage, 0.0, leakage_max, closed, "1/s", "sigma-modification of d_hat", \
      0.0)                                                                                   \
    P(double, projection_width, 0.0, 0.5, closed, "", "projection's boundary layer", 0.0)      \
    P(bool, allow_unstable, 0, 1, closed, "", "skip the eq. 30 check (explicit override)", false)

struct SlflcParams {
    SLFLC_SLFLC_PARAMETERS(SLFLC_PARAMETER_FIELD)
    AxisLimits limits{};
};
SLFLC_DECLARE_PARAMETERS(SlflcParams, "", SLFLC_SLFLC_PARAMETERS)

// The named robust preset: every learnt quantity bounded by construction, the paper's learning
// otherwise. Where `p` leaves them unset, the gains are projected onto [k(0) / 2, 2 k_des] and
// d_hat onto +-g/2 (a payload of a third of the vehicle's mass needs g/3), with a boundary layer
// of a tenth of each interval; the gains leak toward k(0) at 0.01/s (a time constant of 100 s,
// long beside a flight's manoeuvres, short beside the drift it stops).
inline SlflcParams robust_learning(SlflcParams p) noexcept {
    const auto fill = [](double& v, double value) {
        if (std::isnan(v)) v = value;
    };
    fill(p.k1_min, 0.5 * p.k1_initial);
    fill(p.k1_max, 2.0 * p.k1_des);
    fill(p.k2_min, 0.5 * p.k2_initial);
    fill(p.k2_max, 2.0 * p.k2_des);
    fill(p.disturbance_estimate_min, -0.5 * standard_gravity);
    fill(p.disturbance_estimate_max, 0.5 * standard_gravity);
    if (p.projection_width == 0.0) p.projection_width = 0.1;
    if (p.gain_leakage == 0.0) p.gain_leakage = 0.01;
    return p;
}

inline const char* describe(StabilityVerdict v) noexcept {
    switch (v) {
        case StabilityVerdict::stable: return "stable";
        case StabilityVerdict::b1_not_positive: return "b1(0) = k2 + alpha_d must be > 0 (eq. 29)";
        case StabilityVerdict::b3_not_positive: return "b3(0) = k1_des alpha_d must be > 0 (eq. 29)";
        case StabilityVerdict::b1b2_not_above_b3: return "b1(0) b2(0) > b3(0) fails (eq. 30)";
    }
    return "unknown";
}

inline ConfigCheck check(const SlflcParams& p) noexcept {
    if (auto c = check_parameters(p); !c) return c;
    if (auto c = require_bounds("k1_min", p.k1_min, "k1_max", p.k1_max); !c) return c;
    if (auto c = require_bounds("k2_min", p.k2_min, "k2_max", p.k2_max); !c) return c;
    if (auto c = require_bounds("disturbance_estimate_min", p.disturbance_estimate_min,
                                "disturbance_estimate_max", p.disturbance_estimate_max);
        !c)
        return c;
    if (auto c = check_limits(p.limits); !c) return c;
    // what is learnt starts inside its bounds
    struct Bracket {
        const char* min_field;
        double min;
        const char* max_field;
        double max;
        const char* initial_field;
        double initial;
    };
    const Bracket brackets[3] = {
        {"k1_min", p.k1_min, "k1_max", p.k1_max, "k1_initial", p.k1_initial},
        {"k2_min", p.k2_min, "k2_max", p.k2_max, "k2_initial", p.k2_initial},
        {"disturbance_estimate_min", p.disturbance_estimate_min, "disturbance_estimate_max",
         p.disturbance_estimate_max, "disturbance_estimate_initial", p.disturbance_estimate_initial}};
    for (const Bracket& b : brackets) {
        if (is_set(b.min) && !(b.initial >= b.min))
            return config_error(b.min_field, "must not exceed %s = %g (got %g)", b.initial_field,
                                b.initial, b.min);
        if (is_set(b.max) && !(b.initial <= b.max))
            return config_error(b.max_field, "must not be below %s = %g (got %g)", b.initial_field,
                                b.initial, b.max);
    }
    // alpha_d = 0 learns no disturbance: d_hat stays d_hat(0) and the loop is s^2 + k2 s + k1,
    // Hurwitz for positive gains; eq. 30 (which needs b3 = k1_des alpha_d > 0) applies otherwise.
    if (!p.allow_unstable && p.alpha_d > 0.0) {
        const StabilityVerdict v =
            stability_verdict(p.k1_initial, p.k2_initial, p.k1_des, p.k2_des, p.alpha_d);
        if (v != StabilityVerdict::stable) {
            const StabilityCoefficients b = stability_coefficients(
                p.k1_initial, p.k2_initial, p.k1_des, p.k2_des, p.alpha_d);
            return config_error("alpha_d",
                                "%s: b1 b2 = %g, b3 = %g (set allow_unstable to override)",
                                describe(v), b.b1 * b.b2, b.b3);
        }
    }
    return {};
}

// What SL-FLC learns: the gains of eq. 17 and d_hat of eq. 19, and the last c of eq. 12.
struct SlflcState {
    double k1 = 1.0;
    double k2 = 1.0;
    double disturbance_estimate = 0.0;
    double c = 0.0;
};

class SlflcAxis : public AxisBase<SlflcAxis, SlflcParams, SlflcState> {
public:
    static constexpr LawName law{"sl_flc", "SL-FLC", false, "tab:red"};

    static SlflcState initial_state(const SlflcParams& p) noexcept {
        return {p.k1_initial, p.k2_initial, p.disturbance_estimate_initial, 0.0};
    }

    bool advance(const AxisMeasurement&, const AxisOutput& previous, AxisOutput& out, double dt) noexcept {
        SlflcState& s = state_;
        if (acceleration_.valid()) learn(previous, out, dt);
        out.c = s.c;
        finish_step(slflc_feedback(s.k1, s.k2, out.e1, out.e2, s.disturbance_estimate),
                    params_.limits, out, counters_);
        // in_state_range() of the three at once: clamp_to() never leaves them NaN, so their
        // largest magnitude bounds them all. c needs no test: it is finite by construction
        // (eq. 12 of screened errors, a finite e2' and k_des <= gain_max).
        const double largest =
            std::max(std::max(std::fabs(s.k1), std::fabs(s.k2)), std::fabs(s.disturbance_estimate));
        return in_state_range(largest);
    }

    // Work out once what the parameters decide about every step: whether any leakage acts
    // on the gains (sigma-modification or e-modification), called by AxisBase::configure.
    void derive() noexcept {
        gains_leak_ = params_.gain_leakage > 0.0 || params_.e_modification > 0.0;
        dead_zones_ = params_.dead_zone_e1 > 0.0 || params_.dead_zone_e2 > 0.0;
    }

    double k1() const noexcept { return state_.k1; }
    double k2() const noexcept { return state_.k2; }
    double disturbance_estimate() const noexcept { return state_.disturbance_estimate; }

private:
    // Remark 6: errors inside the dead zone do not drive the gain updates.
    static double outside_dead_zone(double e, double threshold) noexcept {
        return std::fabs(e) < threshold ? 0.0 : e;
    }

    // The boundary layer of the projection onto [lo, hi] (0 unless both bounds are set).
    double layer(double lo, double hi) const noexcept {
        return is_set(lo) && is_set(hi) ? params_.projection_width * (hi - lo) : 0.0;
    }

    // Eq. 17 for one gain (projected onto its bounds), then the leakages switched on, stepped
    // exactly, then the bounds.
    double learnt_gain(double k, double alpha, double e, double k_initial, double lo,
                       double hi, double dt) const noexcept {
        const SlflcParams& p = params_;
        const double c = state_.c;
        double next = k + dt * projected_rate(gain_rate(alpha, c, e), k, lo, hi, layer(lo, hi));
        if (gains_leak_) {  // without either, sigma is 0 (or NaN for a non-finite c): no step
            const double sigma = p.gain_leakage + e_modification_sigma(p.e_modification, c);
            if (sigma > 0.0) next = leakage_step(next, k_initial, sigma, dt);
        }
        return clamp_to(next, lo, hi);
    }

    void learn(const AxisOutput& previous, const AxisOutput& out, double dt) noexcept {
        const SlflcParams& p = params_;
        SlflcState& s = state_;
        s.c = closed_loop_error(out.e2_dot, out.e1, out.e2, p.k1_des, p.k2_des);
        // no dead zone (both 0): |e| < 0 never holds, e drives its gain as it is
        const double e1 = dead_zones_ ? outside_dead_zone(out.e1, p.dead_zone_e1) : out.e1;
        const double e2 = dead_zones_ ? outside_dead_zone(out.e2, p.dead_zone_e2) : out.e2;
        s.k1 = learnt_gain(s.k1, p.alpha1, e1, p.k1_initial, p.k1_min, p.k1_max, dt);
        s.k2 = learnt_gain(s.k2, p.alpha2, e2, p.k2_initial, p.k2_min, p.k2_max, dt);
        const double lo = p.disturbance_estimate_min, hi = p.disturbance_estimate_max;
        double delta = dt * projected_rate(disturbance_estimate_rate(p.alpha_d, s.c),
                                           s.disturbance_estimate, lo, hi, layer(lo, hi));
        if (p.disturbance_leakage > 0.0)  // the exact leakage step, as an increment
            delta = leakage_step(s.disturbance_estimate + delta, p.disturbance_estimate_initial,
                                 p.disturbance_leakage, dt) - s.disturbance_estimate;
        if (!winds_up(previous, delta, -1.0))
            s.disturbance_estimate = clamp_to(s.disturbance_estimate + delta,
                                              p.disturbance_estimate_min,
                                              p.disturbance_estimate_max);
    }

    bool gains_leak_ = false, dead_zones_ = false;  // derive()'s (none by default)
};

}  // namespace slflc
