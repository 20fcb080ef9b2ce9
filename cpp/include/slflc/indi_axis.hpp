// Incremental nonlinear dynamic inversion (INDI) of the outer loop on one axis (not in
// the paper), after Smeur, Chu and de Croon (2016/2018) and Tal and Karaman (2021). The plant
// x2' = G v + d is not inverted through a model of d: the command is incremented from the one
// applied, by the difference between the desired and the measured acceleration,
//   a_des = k1 e1 + k2 e2 + r2'            (the FLC law of eqs. 3-4 as the desired acceleration)
//   v_k   = v_f + G^-1 (a_des - a_f)        (indi_command, laws.hpp; G = 1 for eq. 5's v)
// where a_f is the measured acceleration and v_f the command applied on the previous step, both
// through the same low-pass filter, the command first through a model of the actuator's
// response (the lag from command to acceleration: attitude loop and rotors), so that the
// increment compares an acceleration with the command that caused it (Smeur et al., Sec. 4.2,
// who filter the command by the actuator dynamics A(z) and the filter H(z)). Then
// d_hat = a_f - v_f is the filtered disturbance that the increment cancels.
// Choices where the literature is silent (or differs):
//  - the filter is first order, omega_f / (s + omega_f), stepped exactly over dt (Smeur et al.
//    use a second-order Butterworth; first order keeps one state per signal);
//  - a_meas is the axis' measured acceleration when given (an accelerometer: AxisMeasurement's
//    acceleration), else the low-passed velocity difference of the axis' acceleration estimate;
//  - the filters start at the first available a_meas and the command held then (a steady start);
//    on a step before any acceleration is available the command is the plain FLC law;
//  - v_f filters the command after saturation, so the increment cannot wind up.
#pragma once

#include <cmath>

#include "slflc/axis.hpp"
#include "slflc/laws.hpp"
#include "slflc/parameters.hpp"

namespace slflc {

#define SLFLC_INDI_PARAMETERS(P)                                                              \
    P(double, k1, 0.0, gain_max, open_below, "1/s^2", "position gain of a_des (eq. 3)", 1.0)   \
    P(double, k2, 0.0, gain_max, open_below, "1/s", "velocity gain of a_des (eq. 3)", 1.0)     \
    P(double, filter_bandwidth, 0.0, 1e3, open_below, "1/s",                                   \
      "omega_f of the low-pass on a_meas and on the applied command", 20.0)                    \
    P(double, actuator_time_constant, 0.0, time_constant_max, closed, "s",                     \
      "first-order model of the lag from command to acceleration (0: none)", 0.0)

struct IndiParams {
    SLFLC_INDI_PARAMETERS(SLFLC_PARAMETER_FIELD)
    AxisLimits limits{};
};
SLFLC_DECLARE_PARAMETERS(IndiParams, "", SLFLC_INDI_PARAMETERS)

inline ConfigCheck check(const IndiParams& p) noexcept {
    if (auto c = check_parameters(p); !c) return c;
    return check_limits(p.limits);
}

struct IndiState {
    double acceleration_filtered = 0.0;  // a_f
    double command_filtered = 0.0;       // v_f
    double command_response = 0.0;       // the actuator model's output
    bool started = false;
};

class IndiAxis : public AxisBase<IndiAxis, IndiParams, IndiState> {
public:
    static constexpr LawName law{"indi", "INDI", true, "tab:olive"};

    static IndiState initial_state(const IndiParams&) noexcept { return {}; }

    bool advance(const AxisMeasurement&, const AxisOutput& previous, AxisOutput& out, double dt) noexcept {
        const IndiParams& p = params_;
        IndiState& s = state_;
        const double baseline = flc_feedback(p.k1, p.k2, out.e1, out.e2);
        if (!acceleration_.valid()) {  // nothing measured yet: the FLC law
            finish_step(baseline, p.limits, out, counters_);
            return true;
        }
        const double a_meas = acceleration_.value();
        if (!s.started) {
            s.acceleration_filtered = a_meas;
            s.command_filtered = s.command_response = previous.command;
            s.started = true;
        } else {
            s.acceleration_filtered =
                low_pass_step(s.acceleration_filtered, a_meas, p.filter_bandwidth, dt);
            const double tau = p.actuator_time_constant;
            s.command_response = tau > 0.0 ? low_pass_step(s.command_response, previous.command,
                                                           1.0 / tau, dt)
                                           : previous.command;
            s.command_filtered =
                low_pass_step(s.command_filtered, s.command_response, p.filter_bandwidth, dt);
        }
        const double a_des = baseline + out.feedforward;
        const double v = indi_command(s.command_filtered, a_des, s.acceleration_filtered);
        finish_step(v - out.feedforward, p.limits, out, counters_);
        return in_state_range(s.acceleration_filtered) && in_state_range(s.command_filtered) &&
               in_state_range(s.command_response);
    }

    double k1() const noexcept { return params_.k1; }
    double k2() const noexcept { return params_.k2; }
    double disturbance_estimate() const noexcept {
        return state_.acceleration_filtered - state_.command_filtered;
    }
};

}  // namespace slflc
