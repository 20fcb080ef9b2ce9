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
#include "slflc/parameters.hpp"

namespace slflc {

#define SLFLC_DOB_FLC_PARAMETERS(P)                                                          \
    P(double, k1, 0.0, gain_max, open_below, "1/s^2", "position gain (eq. 10)", 1.0)          \
    P(double, k2, 0.0, gain_max, open_below, "1/s", "velocity gain (eq. 10)", 1.0)            \
    P(double, observer_gain, 0.0, observer_gain_max, open_below, "1/s",                       \
      "L: the estimate's bandwidth", 1.0)                                                    \
    P(double, disturbance_estimate_initial, -value_max, value_max, closed, "m/s^2", "d_hat(0)", \
      0.0)                                                                                   \
    P(double, disturbance_estimate_min, -value_max, value_max, closed_or_unset, "m/s^2",      \
      "lower bound on d_hat (unset: none)", unset)                                           \
    P(double, disturbance_estimate_max, -value_max, value_max, closed_or_unset, "m/s^2",      \
      "upper bound on d_hat (unset: none)", unset)

struct DobFlcParams {
    SLFLC_DOB_FLC_PARAMETERS(SLFLC_PARAMETER_FIELD)
    AxisLimits limits{};
};
SLFLC_DECLARE_PARAMETERS(DobFlcParams, "", SLFLC_DOB_FLC_PARAMETERS)

inline ConfigCheck check(const DobFlcParams& p) noexcept {
    if (auto c = check_parameters(p); !c) return c;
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
    static constexpr LawName law{"dob_flc", "DOB-FLC", false, "tab:purple"};

    static DobFlcState initial_state(const DobFlcParams& p) noexcept {
        return {0.0, p.disturbance_estimate_initial, false};
    }

    bool advance(const AxisMeasurement& m, const AxisOutput&, AxisOutput& out, double dt) noexcept {
        DobFlcState& s = state_;
        const double L = params_.observer_gain;
        if (!s.started) {  // choose z so that the first estimate equals d_hat(0)
            s.z = params_.disturbance_estimate_initial - L * m.velocity;
            s.started = true;
        }
        s.disturbance_estimate = clamp_to(observer_estimate(L, s.z, m.velocity),
                                          params_.disturbance_estimate_min,
                                          params_.disturbance_estimate_max);
        finish_step(slflc_feedback(params_.k1, params_.k2, out.e1, out.e2, s.disturbance_estimate),
                    params_.limits, out, counters_);
        s.z = observer_state_step(L, s.z, m.velocity, out.command, dt);
        return in_state_range(s.z) && in_state_range(s.disturbance_estimate);
    }

    double k1() const noexcept { return params_.k1; }
    double k2() const noexcept { return params_.k2; }
    double disturbance_estimate() const noexcept { return state_.disturbance_estimate; }
};

}  // namespace slflc
