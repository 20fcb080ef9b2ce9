// Traditional feedback-linearisation control of one axis (Section II-A, eqs. 3-4), with an
// optional constant disturbance offset (the fixed d_hat(0) trim of the paper's experiments).
#pragma once

#include "slflc/axis.hpp"
#include "slflc/laws.hpp"

namespace slflc {

struct FlcParams {
    double k1 = 1.0;
    double k2 = 1.0;
    double disturbance_offset = 0.0;  // constant d subtracted from u_b (0 = plain eq. 3)
    AxisLimits limits{};
};

inline ConfigCheck check(const FlcParams& p) noexcept {
    if (auto c = require_positive_up_to("k1", p.k1, gain_max); !c) return c;
    if (auto c = require_positive_up_to("k2", p.k2, gain_max); !c) return c;
    if (auto c = require_magnitude("disturbance_offset", p.disturbance_offset, value_max); !c)
        return c;
    return check_limits(p.limits);
}

class FlcAxis {
public:
    // Returns the check; the axis keeps its previous parameters when it fails.
    ConfigCheck configure(const FlcParams& params) noexcept {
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
    }

    AxisOutput step(const AxisMeasurement& m, const AxisReference& r, double dt) noexcept {
        const AxisOutput saved = out_;
        const AccelerationEstimator saved_acceleration = acceleration_;
        if (!begin_step(m, r, dt, acceleration_, out_, counters_)) return out_;
        finish_step(flc_feedback(params_.k1, params_.k2, out_.e1, out_.e2) -
                        params_.disturbance_offset,
                    params_.limits, out_, counters_);
        accept_step(true, saved, saved_acceleration, out_, acceleration_, counters_);
        return out_;
    }

    double k1() const noexcept { return params_.k1; }
    double k2() const noexcept { return params_.k2; }
    double disturbance_estimate() const noexcept { return params_.disturbance_offset; }
    const FlcParams& params() const noexcept { return params_; }
    const AxisCounters& counters() const noexcept { return counters_; }

private:
    FlcParams params_{};
    AccelerationEstimator acceleration_{};
    AxisOutput out_{};
    AxisCounters counters_{};
};

}  // namespace slflc
