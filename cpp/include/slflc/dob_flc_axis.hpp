// FLC with a nonlinear disturbance observer (Remark 4; Chen et al., IEEE TIE 2000, ref. [40]):
// the baseline that observes d instead of learning gains. The law is eq. 10 with fixed gains and
// the observer's estimate in place of the learnt d_hat. The observer needs no acceleration:
//   d_hat = z + L x2,   z' = -L z - L (L x2 + v),   hence d_hat' = L (d - d_hat),
// where v is the virtual control actually applied. z is propagated exactly over each step with
// x2 and v held (stable for any L dt).
#pragma once

#include <cmath>

#include "slflc/axis.hpp"
#include "slflc/laws.hpp"

namespace slflc {

struct DobFlcParams {
    double k1 = 1.0;
    double k2 = 1.0;
    double observer_gain = 1.0;  // L (1/s): the estimate's bandwidth
    double disturbance_estimate_initial = 0.0;
    double disturbance_estimate_min = unset, disturbance_estimate_max = unset;
    AxisLimits limits{};
};

inline ConfigCheck check(const DobFlcParams& p) noexcept {
    if (auto c = require_positive_up_to("k1", p.k1, gain_max); !c) return c;
    if (auto c = require_positive_up_to("k2", p.k2, gain_max); !c) return c;
    if (auto c = require_positive_up_to("observer_gain", p.observer_gain, observer_gain_max); !c)
        return c;
    if (auto c = require_magnitude("disturbance_estimate_initial", p.disturbance_estimate_initial,
                                   value_max);
        !c)
        return c;
    if (auto c = require_bounds("disturbance_estimate_min", p.disturbance_estimate_min,
                                "disturbance_estimate_max", p.disturbance_estimate_max);
        !c)
        return c;
    return check_limits(p.limits);
}

class DobFlcAxis {
public:
    ConfigCheck configure(const DobFlcParams& params) noexcept {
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
        z_ = 0.0;
        started_ = false;
        disturbance_estimate_ = params_.disturbance_estimate_initial;
    }

    AxisOutput step(const AxisMeasurement& m, const AxisReference& r, double dt) noexcept {
        const AxisOutput saved = out_;
        const AccelerationEstimator saved_acceleration = acceleration_;
        const double saved_z = z_, saved_estimate = disturbance_estimate_;
        const bool saved_started = started_;
        if (!begin_step(m, r, dt, acceleration_, out_, counters_)) return out_;
        const double L = params_.observer_gain;
        if (!started_) {  // choose z so that the first estimate equals d_hat(0)
            z_ = params_.disturbance_estimate_initial - L * m.velocity;
            started_ = true;
        }
        disturbance_estimate_ = clamp_to(observer_estimate(L, z_, m.velocity),
                                         params_.disturbance_estimate_min,
                                         params_.disturbance_estimate_max);
        finish_step(slflc_feedback(params_.k1, params_.k2, out_.e1, out_.e2, disturbance_estimate_),
                    params_.limits, out_, counters_);
        // Exact step of z' = -L z + f with f = -L (L x2 + v) held over dt.
        const double forcing = -L * (L * m.velocity + out_.command);
        const double decay = std::exp(-L * dt);
        z_ = decay * z_ + (1.0 - decay) * forcing / L;
        if (!accept_step(in_state_range(z_) && in_state_range(disturbance_estimate_), saved,
                         saved_acceleration, out_, acceleration_, counters_)) {
            z_ = saved_z;
            disturbance_estimate_ = saved_estimate;
            started_ = saved_started;
        }
        return out_;
    }

    double k1() const noexcept { return params_.k1; }
    double k2() const noexcept { return params_.k2; }
    double disturbance_estimate() const noexcept { return disturbance_estimate_; }
    const DobFlcParams& params() const noexcept { return params_; }
    const AxisCounters& counters() const noexcept { return counters_; }

private:
    DobFlcParams params_{};
    AccelerationEstimator acceleration_{};
    AxisOutput out_{};
    AxisCounters counters_{};
    double z_ = 0.0;
    double disturbance_estimate_ = 0.0;
    bool started_ = false;
};

}  // namespace slflc
