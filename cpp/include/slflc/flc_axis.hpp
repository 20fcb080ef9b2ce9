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

struct FlcState {};  // FLC learns and integrates nothing

class FlcAxis : public AxisBase<FlcAxis, FlcParams, FlcState> {
public:
    static FlcState initial_state(const FlcParams&) noexcept { return {}; }

    bool advance(const AxisMeasurement&, const AxisOutput&, double) noexcept {
        finish_step(flc_feedback(params_.k1, params_.k2, out_.e1, out_.e2) -
                        params_.disturbance_offset,
                    params_.limits, out_, counters_);
        return true;
    }

    double k1() const noexcept { return params_.k1; }
    double k2() const noexcept { return params_.k2; }
    double disturbance_estimate() const noexcept { return params_.disturbance_offset; }
};

}  // namespace slflc
