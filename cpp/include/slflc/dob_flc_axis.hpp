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

struct DobFlcState {
    double z = 0.0;                     // the observer's auxiliary state
    double disturbance_estimate = 0.0;  // d_hat
    bool started = false;               // z chosen from the first measurement
};

class DobFlcAxis : public AxisBase<DobFlcAxis, DobFlcParams, DobFlcState> {
public:
    static DobFlcState initial_state(const DobFlcParams& p) noexcept {
        return {0.0, p.disturbance_estimate_initial, false};
    }

    bool advance(const AxisMeasurement& m, const AxisOutput&, double dt) noexcept {
        DobFlcState& s = state_;
        const double L = params_.observer_gain;
        if (!s.started) {  // choose z so that the first estimate equals d_hat(0)
            s.z = params_.disturbance_estimate_initial - L * m.velocity;
            s.started = true;
        }
        s.disturbance_estimate = clamp_to(observer_estimate(L, s.z, m.velocity),
                                          params_.disturbance_estimate_min,
                                          params_.disturbance_estimate_max);
        finish_step(slflc_feedback(params_.k1, params_.k2, out_.e1, out_.e2, s.disturbance_estimate),
                    params_.limits, out_, counters_);
        s.z = observer_state_step(L, s.z, m.velocity, out_.command, dt);
        return in_state_range(s.z) && in_state_range(s.disturbance_estimate);
    }

    double k1() const noexcept { return params_.k1; }
    double k2() const noexcept { return params_.k2; }
    double disturbance_estimate() const noexcept { return state_.disturbance_estimate; }
};

}  // namespace slflc
