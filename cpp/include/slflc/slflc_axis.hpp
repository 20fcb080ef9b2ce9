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

#include "slflc/axis.hpp"
#include "slflc/laws.hpp"
#include "slflc/stability.hpp"

namespace slflc {

struct SlflcParams {
    double k1_des = 1.0;  // desired gains of eq. 12
    double k2_des = 1.0;
    double k1_initial = 1.0;  // k(0)
    double k2_initial = 1.0;
    double disturbance_estimate_initial = 0.0;  // d_hat(0)
    double alpha1 = 0.0;  // learning rates of eq. 17
    double alpha2 = 0.0;
    double alpha_d = 0.0;  // learning rate of eq. 19
    double dead_zone_e1 = 0.0;  // |e1| below this does not drive k1 (Remark 6)
    double dead_zone_e2 = 0.0;  // |e2| below this does not drive k2
    double k1_min = unset, k1_max = unset;
    double k2_min = unset, k2_max = unset;
    double disturbance_estimate_min = unset, disturbance_estimate_max = unset;
    bool allow_unstable = false;  // skip the eq. 30 check (explicit override)
    AxisLimits limits{};
};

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
    if (auto c = require_positive_up_to("k1_des", p.k1_des, gain_max); !c) return c;
    if (auto c = require_positive_up_to("k2_des", p.k2_des, gain_max); !c) return c;
    if (auto c = require_positive_up_to("k1_initial", p.k1_initial, gain_max); !c) return c;
    if (auto c = require_positive_up_to("k2_initial", p.k2_initial, gain_max); !c) return c;
    if (auto c = require_magnitude("disturbance_estimate_initial", p.disturbance_estimate_initial,
                                   value_max);
        !c)
        return c;
    if (auto c = require_nonnegative_up_to("alpha1", p.alpha1, learning_rate_max); !c) return c;
    if (auto c = require_nonnegative_up_to("alpha2", p.alpha2, learning_rate_max); !c) return c;
    if (auto c = require_nonnegative_up_to("alpha_d", p.alpha_d, learning_rate_max); !c) return c;
    if (auto c = require_nonnegative_up_to("dead_zone_e1", p.dead_zone_e1, value_max); !c)
        return c;
    if (auto c = require_nonnegative_up_to("dead_zone_e2", p.dead_zone_e2, value_max); !c)
        return c;
    if (auto c = require_bounds("k1_min", p.k1_min, "k1_max", p.k1_max); !c) return c;
    if (auto c = require_bounds("k2_min", p.k2_min, "k2_max", p.k2_max); !c) return c;
    if (auto c = require_bounds("disturbance_estimate_min", p.disturbance_estimate_min,
                                "disturbance_estimate_max", p.disturbance_estimate_max);
        !c)
        return c;
    if (auto c = check_limits(p.limits); !c) return c;
    if (!p.allow_unstable) {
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

class SlflcAxis {
public:
    ConfigCheck configure(const SlflcParams& params) noexcept {
        ConfigCheck c = check(params);
        if (c) {
            params_ = params;
            acceleration_.set_time_constant(params.limits.acceleration_filter_tau);
            reset();
        }
        return c;
    }

    void reset() noexcept {
        acceleration_.reset();
        out_ = AxisOutput{};
        out_.command = initial_command(params_.limits);
        counters_ = AxisCounters{};
        k1_ = params_.k1_initial;
        k2_ = params_.k2_initial;
        disturbance_estimate_ = params_.disturbance_estimate_initial;
        c_ = 0.0;
    }

    AxisOutput step(const AxisMeasurement& m, const AxisReference& r, double dt) noexcept {
        // The previous step's saturation decides the anti-windup of d_hat below.
        const AxisOutput previous = out_;
        const AccelerationEstimator saved_acceleration = acceleration_;
        const double saved[4] = {k1_, k2_, disturbance_estimate_, c_};
        if (!begin_step(m, r, dt, acceleration_, out_, counters_)) return out_;
        if (acceleration_.valid()) learn(previous, dt);
        finish_step(slflc_feedback(k1_, k2_, out_.e1, out_.e2, disturbance_estimate_),
                    params_.limits, out_, counters_);
        const bool state_ok = in_state_range(k1_) && in_state_range(k2_) &&
                              in_state_range(disturbance_estimate_) && std::isfinite(c_);
        if (!accept_step(state_ok, previous, saved_acceleration, out_, acceleration_,
                         counters_)) {
            k1_ = saved[0];
            k2_ = saved[1];
            disturbance_estimate_ = saved[2];
            c_ = saved[3];
        }
        return out_;
    }

    double k1() const noexcept { return k1_; }
    double k2() const noexcept { return k2_; }
    double disturbance_estimate() const noexcept { return disturbance_estimate_; }
    double closed_loop_error_value() const noexcept { return c_; }
    const SlflcParams& params() const noexcept { return params_; }
    const AxisCounters& counters() const noexcept { return counters_; }

private:
    // Remark 6: errors inside the dead zone do not drive the gain updates.
    static double outside_dead_zone(double e, double threshold) noexcept {
        return std::fabs(e) < threshold ? 0.0 : e;
    }

    void learn(const AxisOutput& previous, double dt) noexcept {
        const SlflcParams& p = params_;
        c_ = closed_loop_error(out_.e2_dot, out_.e1, out_.e2, p.k1_des, p.k2_des);
        const double e1 = outside_dead_zone(out_.e1, p.dead_zone_e1);
        const double e2 = outside_dead_zone(out_.e2, p.dead_zone_e2);
        k1_ = clamp_to(k1_ + dt * gain_rate(p.alpha1, c_, e1), p.k1_min, p.k1_max);
        k2_ = clamp_to(k2_ + dt * gain_rate(p.alpha2, c_, e2), p.k2_min, p.k2_max);
        const double delta = dt * disturbance_estimate_rate(p.alpha_d, c_);
        if (!winds_up(previous, delta, -1.0))
            disturbance_estimate_ = clamp_to(disturbance_estimate_ + delta,
                                             p.disturbance_estimate_min, p.disturbance_estimate_max);
    }

    SlflcParams params_{};
    AccelerationEstimator acceleration_{};
    AxisOutput out_{};
    AxisCounters counters_{};
    double k1_ = 1.0;
    double k2_ = 1.0;
    double disturbance_estimate_ = 0.0;
    double c_ = 0.0;
};

}  // namespace slflc
