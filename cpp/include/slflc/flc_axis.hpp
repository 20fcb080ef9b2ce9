// Traditional feedback-linearisation control of one axis (Section II-A, eqs. 3-4), with an
// optional constant disturbance offset (the fixed d_hat(0) trim of the paper's experiments).
#pragma once

#include "slflc/axis.hpp"
#include "slflc/laws.hpp"
#include "slflc/parameters.hpp"

namespace slflc {

#define SLFLC_FLC_PARAMETERS(P)                                                              \
    P(double, k1, 0.0, gain_max, open_below, "1/s^2", "position gain (eq. 3)", 1.0)           \
    P(double, k2, 0.0, gain_max, open_below, "1/s", "velocity gain (eq. 3)", 1.0)             \
    P(double, disturbance_offset, -value_max, value_max, closed, "m/s^2",                     \
      "constant d subtracted from u_b (0: plain eq. 3)", 0.0)

struct FlcParams {
    SLFLC_FLC_PARAMETERS(SLFLC_PARAMETER_FIELD)
    AxisLimits limits{};
};
SLFLC_DECLARE_PARAMETERS(FlcParams, "", SLFLC_FLC_PARAMETERS)

inline ConfigCheck check(const FlcParams& p) noexcept {
    if (auto c = check_parameters(p); !c) return c;
    return check_limits(p.limits);
}

struct FlcState {};  // FLC learns and integrates nothing

class FlcAxis : public AxisBase<FlcAxis, FlcParams, FlcState> {
public:
    static constexpr LawName law{"flc", "FLC", false, "tab:blue"};

    static FlcState initial_state(const FlcParams&) noexcept { return {}; }

    bool advance(const AxisMeasurement&, const AxisOutput&, AxisOutput& out, double) noexcept {
        finish_step(flc_feedback(params_.k1, params_.k2, out.e1, out.e2) -
                        params_.disturbance_offset,
                    params_.limits, out, counters_);
        return true;
    }

    double k1() const noexcept { return params_.k1; }
    double k2() const noexcept { return params_.k2; }
    double disturbance_estimate() const noexcept { return params_.disturbance_offset; }
};

}  // namespace slflc
