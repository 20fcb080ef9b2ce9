// FLC with integral action (Section II-B, eq. 8).
//
// Anti-windup (the paper is silent): conditional integration -- the integral of e1 is frozen on
// any step whose command is saturated and whose integration would push it further into the
// limit -- plus an optional clamp |integral(e1)| <= integral_limit.
#pragma once

#include "slflc/axis.hpp"
#include "slflc/laws.hpp"
#include "slflc/parameters.hpp"

namespace slflc {

#define SLFLC_FLC_I_PARAMETERS(P)                                                            \
    P(double, k1, 0.0, gain_max, open_below, "1/s^2", "position gain (eq. 8)", 1.0)           \
    P(double, k2, 0.0, gain_max, open_below, "1/s", "velocity gain (eq. 8)", 1.0)             \
    P(double, k_int, 0.0, gain_max, open_below, "1/s^3", "integral gain (eq. 8)", 0.1)        \
    P(double, integral_limit, 0.0, value_max, open_below_or_unset, "m s",                     \
      "bound on |integral(e1)| (unset: none)", unset)

struct FlcIParams {
    SLFLC_FLC_I_PARAMETERS(SLFLC_PARAMETER_FIELD)
    AxisLimits limits{};
};
SLFLC_DECLARE_PARAMETERS(FlcIParams, "", SLFLC_FLC_I_PARAMETERS)

inline ConfigCheck check(const FlcIParams& p) noexcept {
    if (auto c = check_parameters(p); !c) return c;
    // The error dynamics (eq. 9) are s^3 + k2 s^2 + k1 s + k_int: Hurwitz iff k1 k2 > k_int.
    if (!(p.k1 * p.k2 > p.k_int))
        return config_error("k_int", "must be below k1*k2 = %g for a stable loop (eq. 9) (got %g)",
                            p.k1 * p.k2, p.k_int);
    return check_limits(p.limits);
}

struct FlcIState {
    double integral = 0.0;  // integral of e1
};

class FlcIAxis : public AxisBase<FlcIAxis, FlcIParams, FlcIState> {
public:
    static constexpr LawName law{"flc_i", "FLC-I", false, "tab:green"};

    static FlcIState initial_state(const FlcIParams&) noexcept { return {}; }

    bool advance(const AxisMeasurement&, const AxisOutput&, AxisOutput& out, double dt) noexcept {
        double& integral = state_.integral;
        finish_step(flc_i_feedback(params_.k1, params_.k2, params_.k_int, out.e1, out.e2,
                                   integral),
                    params_.limits, out, counters_);
        const double delta = out.e1 * dt;
        if (!winds_up(out, delta, +1.0)) {
            const double limit = params_.integral_limit;
            integral = is_set(limit) ? clamp_to(integral + delta, -limit, limit) : integral + delta;
        }
        return in_state_range(integral);
    }

    double k1() const noexcept { return params_.k1; }
    double k2() const noexcept { return params_.k2; }
    double integral() const noexcept { return state_.integral; }
    // The integral action expressed as an equivalent disturbance estimate (-k_int * integral).
    double disturbance_estimate() const noexcept { return -params_.k_int * state_.integral; }
};

}  // namespace slflc
