// What every single-axis position controller shares: the plain structs in and out, configuration
// checks that name the failing field, input validation, the acceleration estimate and saturation.
//
// An axis controls one second-order channel x1' = x2, x2' = v + d, where v is the "virtual
// control" (a desired acceleration) that the caller turns into a plant input through its
// feedback-linearising map beta (eq. 5). NaN means "unset" for optional settings.
#pragma once

#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <limits>

#include "slflc/filtered_difference.hpp"
#include "slflc/laws.hpp"

namespace slflc {

inline constexpr double unset = std::numeric_limits<double>::quiet_NaN();

inline constexpr double standard_gravity = 9.81;  // m/s^2, the one value of g in the project

inline bool is_set(double value) noexcept { return !std::isnan(value); }

// Sane ranges. A step is rejected (state untouched, last command held) when dt is outside
// [dt_min, dt_max] or a measurement or reference exceeds input_max in magnitude; a step whose
// arithmetic would take the internal state (learnt gains, d_hat, integral, observer state)
// beyond state_max, or anything to Inf or NaN, is rejected as an overflow. configure() bounds
// every parameter to a range (below) in which ordinary inputs cannot overflow.
inline constexpr double dt_min = 1e-5;           // s
inline constexpr double dt_max = 1.0;            // s
inline constexpr double input_max = 1e6;         // |measurement|, |reference| (SI units)
inline constexpr double state_max = 1e12;        // |k1|, |k2|, |d_hat|, |integral|, |z|
inline constexpr double gain_max = 1e4;          // k1, k2, k_des, k(0), k_int
inline constexpr double learning_rate_max = 1e3;  // alpha1, alpha2, alpha_d
inline constexpr double observer_gain_max = 1e3;  // L (1/s)
inline constexpr double value_max = 1e6;  // |bounds|, |command limits|, dead zones, offsets
inline constexpr double time_constant_max = 100.0;  // acceleration_filter_tau (s)

// A measurement of the channel. acceleration is optional (NaN = not measured): when it is unset
// the controller estimates x2' by a filtered finite difference of velocity.
struct AxisMeasurement {
    double position = 0.0;
    double velocity = 0.0;
    double acceleration = unset;
};

// The reference r1, r2 = r1', and r2' (the feed-forward of eq. 4).
struct AxisReference {
    double position = 0.0;
    double velocity = 0.0;
    double acceleration = 0.0;
};

enum class StepStatus : std::uint8_t {
    ok = 0,
    rejected_measurement,  // NaN or Inf in the measurement
    rejected_reference,    // NaN or Inf in the reference
    rejected_dt,           // dt outside [dt_min, dt_max] (or not finite)
    rejected_overflow,     // the step's arithmetic would leave the finite range (or state_max)
    not_configured,        // a run-time-chosen controller (AxisController) that has no law yet
};

inline const char* to_string(StepStatus status) noexcept {
    switch (status) {
        case StepStatus::ok: return "ok";
        case StepStatus::rejected_measurement: return "rejected_measurement";
        case StepStatus::rejected_reference: return "rejected_reference";
        case StepStatus::rejected_dt: return "rejected_dt";
        case StepStatus::rejected_overflow: return "rejected_overflow";
        case StepStatus::not_configured: return "not_configured";
    }
    return "unknown";
}

// One step's result. On a rejected step the controller holds its last valid command and its
// internal state is untouched; `command` is always finite.
struct AxisOutput {
    double command = 0.0;      // virtual control v = u_b + u_f, inside [command_min, command_max]
    double feedback = 0.0;     // u_b before saturation
    double feedforward = 0.0;  // u_f
    double e1 = 0.0;
    double e2 = 0.0;
    double e2_dot = 0.0;  // the estimate used this step
    double c = unset;     // SL-FLC's learning signal c of eq. 12 (NaN for the other laws)
    bool saturated = false;
    StepStatus status = StepStatus::ok;
};

// Result of checking a configuration, without exceptions or allocation.
struct ConfigCheck {
    bool ok = true;
    char field[48] = {};
    char message[224] = {};

    explicit operator bool() const noexcept { return ok; }
};

inline ConfigCheck config_error(const char* field, const char* format, ...) noexcept {
    ConfigCheck check;
    check.ok = false;
    std::snprintf(check.field, sizeof check.field, "%s", field);
    char detail[176];
    va_list args;
    va_start(args, format);
    std::vsnprintf(detail, sizeof detail, format, args);
    va_end(args);
    std::snprintf(check.message, sizeof check.message, "%s: %s", field, detail);
    return check;
}

inline ConfigCheck require_positive(const char* field, double value) noexcept {
    if (std::isfinite(value) && value > 0.0) return {};
    return config_error(field, "must be a finite number > 0 (got %g)", value);
}

inline ConfigCheck require_nonnegative(const char* field, double value) noexcept {
    if (std::isfinite(value) && value >= 0.0) return {};
    return config_error(field, "must be a finite number >= 0 (got %g)", value);
}

inline ConfigCheck require_finite(const char* field, double value) noexcept {
    if (std::isfinite(value)) return {};
    return config_error(field, "must be a finite number (got %g)", value);
}

// value in (0, max].
inline ConfigCheck require_positive_up_to(const char* field, double value, double max) noexcept {
    if (std::isfinite(value) && value > 0.0 && value <= max) return {};
    return config_error(field, "must be in (0, %g] (got %g)", max, value);
}
// value in [0, max].
inline ConfigCheck require_nonnegative_up_to(const char* field, double value,
                                             double max) noexcept {
    if (std::isfinite(value) && value >= 0.0 && value <= max) return {};
    return config_error(field, "must be in [0, %g] (got %g)", max, value);
}
// |value| <= max.
inline ConfigCheck require_magnitude(const char* field, double value, double max) noexcept {
    if (std::isfinite(value) && std::fabs(value) <= max) return {};
    return config_error(field, "must be in [-%g, %g] (got %g)", max, max, value);
}

// An optional bound pair: each either NaN (unset) or in [-value_max, value_max], and min < max
// when both are set.
inline ConfigCheck require_bounds(const char* min_field, double min, const char* max_field,
                                  double max) noexcept {
    if (is_set(min) && !(std::isfinite(min) && std::fabs(min) <= value_max))
        return config_error(min_field, "must be in [-%g, %g] or unset (NaN) (got %g)", value_max,
                            value_max, min);
    if (is_set(max) && !(std::isfinite(max) && std::fabs(max) <= value_max))
        return config_error(max_field, "must be in [-%g, %g] or unset (NaN) (got %g)", value_max,
                            value_max, max);
    if (is_set(min) && is_set(max) && !(min < max))
        return config_error(max_field, "must be greater than %s = %g (got %g)", min_field, min, max);
    return {};
}

// Clamp to optional bounds; NaN bounds are ignored. Never returns NaN: a NaN value is taken as
// 0 (and then clamped).
inline double clamp_to(double value, double min, double max) noexcept {
    value = value == value ? value : 0.0;  // NaN is taken as 0
    value = min > value ? min : value;     // false for an unset (NaN) bound: no test of its own
    return max < value ? max : value;
}

// Settings every axis has: the command limits and the acceleration estimator.
struct AxisLimits {
    double command_min = unset;  // lower bound on v = u_b + u_f
    double command_max = unset;  // upper bound on v
    // Time constant (s) of the first-order low-pass applied to the finite difference of the
    // measured velocity when no acceleration is measured; 0 = raw backward difference.
    double acceleration_filter_tau = 0.0;
};

inline ConfigCheck check_limits(const AxisLimits& limits) noexcept {
    if (auto c = require_bounds("command_min", limits.command_min, "command_max",
                                limits.command_max);
        !c)
        return c;
    return require_nonnegative_up_to("acceleration_filter_tau", limits.acceleration_filter_tau,
                                     time_constant_max);
}

// The command held before the first valid step: 0, inside the limits.
inline double initial_command(const AxisLimits& limits) noexcept {
    return clamp_to(0.0, limits.command_min, limits.command_max);
}

// Estimate of the measured channel's acceleration x2'. Uses a measured acceleration when one is
// given; otherwise a backward difference of velocity, (x2[k] - x2[k-1]) / dt, through a
// first-order low-pass with time constant tau (exact discretisation). Before two samples exist
// the estimate is not available (`valid()` is false).
class AccelerationEstimator {
public:
    void set_time_constant(double tau) noexcept {
        tau_ = tau;
        blend_dt_ = unset;  // the step gain is worked out afresh
    }
    void reset() noexcept { filter_.reset(); }

    // x2' from the measured acceleration when it is finite, else the filtered difference of
    // the velocity (nothing on the very first sample).
    double update(double velocity, double measured_acceleration, double dt) noexcept {
        if (std::isfinite(measured_acceleration)) {
            filter_.assign(measured_acceleration);
            filter_.hold(velocity);
        } else {
            filter_.update(velocity, dt, blend(dt));
        }
        return filter_.value();
    }

    bool valid() const noexcept { return filter_.valid(); }
    double value() const noexcept { return filter_.value(); }

private:
    // low_pass_blend(dt, tau), worked out again only when dt changes (a fixed-rate loop pays
    // one exp per configuration, not one per step)
    double blend(double dt) noexcept {
        if (!(dt == blend_dt_)) {
            blend_dt_ = dt;
            blend_ = low_pass_blend(dt, tau_);
        }
        return blend_;
    }

    double tau_ = 0.0;
    double blend_dt_ = unset, blend_ = 1.0;
    FilteredDifference<double> filter_{};
};

// Finite and |value| <= input_max (false for NaN and Inf).
inline bool in_input_range(double value) noexcept { return std::fabs(value) <= input_max; }

// dt inside [dt_min, dt_max] (false for NaN, Inf, zero, negatives and denormals).
inline bool in_dt_range(double dt) noexcept { return dt >= dt_min && dt <= dt_max; }

// Finite state inside +-state_max.
inline bool in_state_range(double value) noexcept { return std::fabs(value) <= state_max; }

inline bool all_finite(const AxisMeasurement& m) noexcept {
    // acceleration may be NaN (= not measured) but never +-Inf or beyond input_max
    return in_input_range(m.position) && in_input_range(m.velocity) &&
           (std::isnan(m.acceleration) || in_input_range(m.acceleration));
}

inline bool all_finite(const AxisReference& r) noexcept {
    return in_input_range(r.position) && in_input_range(r.velocity) &&
           in_input_range(r.acceleration);
}

// Checks shared by all axes at the start of a step. Returns ok or the rejection reason.
inline StepStatus screen_inputs(const AxisMeasurement& m, const AxisReference& r,
                                double dt) noexcept {
    if (!in_dt_range(dt)) return StepStatus::rejected_dt;
    if (!all_finite(m)) return StepStatus::rejected_measurement;
    if (!all_finite(r)) return StepStatus::rejected_reference;
    return StepStatus::ok;
}

// Counters every axis keeps.
struct AxisCounters {
    std::uint64_t steps = 0;
    std::uint64_t rejected = 0;
    std::uint64_t saturated = 0;
};

// The part of a step every law shares: screen the inputs, form the errors and the acceleration
// estimate. Returns false (and fills `out` with the held command) when the step is rejected.
inline bool begin_step(const AxisMeasurement& m, const AxisReference& r, double dt,
                       AccelerationEstimator& acceleration, AxisOutput& last,
                       AxisCounters& counters) noexcept {
    ++counters.steps;
    const StepStatus status = screen_inputs(m, r, dt);
    if (status != StepStatus::ok) {
        ++counters.rejected;
        last.status = status;
        return false;
    }
    last.status = StepStatus::ok;
    last.e1 = r.position - m.position;
    last.e2 = r.velocity - m.velocity;
    const double x2_dot = acceleration.update(m.velocity, m.acceleration, dt);
    last.e2_dot = acceleration.valid() ? r.acceleration - x2_dot : 0.0;
    last.feedforward = feedforward(r.acceleration);
    return true;
}

// The part every law shares at the end of a step: add the feed-forward, saturate, count.
// Returns true when the command hit a limit.
inline bool finish_step(double feedback, const AxisLimits& limits, AxisOutput& out,
                        AxisCounters& counters) noexcept {
    out.feedback = feedback;
    const double raw = feedback + out.feedforward;
    out.command = clamp_to(raw, limits.command_min, limits.command_max);
    out.saturated = out.command != raw;
    if (out.saturated) ++counters.saturated;
    return out.saturated;
}

// The last check of every step: the output is finite and `state_ok` (no state left its range).
// The law's own outputs are the feedback and the command; the feed-forward (r2') and e2' are
// finite by construction (begin_step() forms them from screened inputs, dt >= dt_min, and the
// estimator's low-pass keeps its value between finite ones). x - x is 0 for a finite x and NaN
// otherwise: one compare for both.
inline bool step_stands(bool state_ok, const AxisOutput& out) noexcept {
    return state_ok && (out.command - out.command) + (out.feedback - out.feedback) == 0.0;
}

// True when moving an accumulated state by `delta` would push a saturated command further into
// its limit (used for conditional-integration anti-windup of integrators and estimates whose
// effect on the command has sign `effect_sign`).
inline bool winds_up(const AxisOutput& out, double delta, double effect_sign) noexcept {
    if (!out.saturated) return false;
    const double push = delta * effect_sign;
    const double raw = out.feedback + out.feedforward;
    return (raw > out.command && push > 0.0) || (raw < out.command && push < 0.0);
}

// What the laws share, written once: configuration (the law's check; on failure the old
// parameters stay), reset, and the frame of every step -- screen the inputs, form the errors and
// the acceleration estimate, let the law compute its feedback and update what it learns, then
// reject the step as an overflow (restoring everything) if any of it left its range. The step's
// output is built apart from the last one and replaces it only when the step stands, so that
// standing steps copy no output; the rare overflow restores the state and the estimator.
//
// A law derives from AxisBase<Law, Params, State> (CRTP) and supplies
//   static State initial_state(const Params&)   what reset() starts from;
//   bool advance(const AxisMeasurement&, const AxisOutput& previous, AxisOutput& out, double dt)
//        the law's part of a step: call finish_step() on `out` with its feedback, update
//        state_, and return false if the state left its range (`previous`: the last step's
//        output);
//   k1(), k2(), disturbance_estimate()          its gains and estimate as the paper names them.
// A law's identity, declared once in its axis class (`static constexpr LawName law`): its key in
// scenarios and on the command line, its label in tables and figures, whether it is flown with a
// measured acceleration (AxisMeasurement::acceleration) where one exists, and its colour in plots
// (a matplotlib colour name).
struct LawName {
    const char* key;
    const char* label;
    bool accelerometer;
    const char* colour;
};

template <class Law, class Params, class State>
class AxisBase {
public:
    using params_type = Params;

    // Returns the check; the axis keeps its previous parameters when it fails.
    ConfigCheck configure(const Params& params) noexcept {
        ConfigCheck c = check(params);
        if (c) {
            params_ = params;
            acceleration_.set_time_constant(params.limits.acceleration_filter_tau);
            static_cast<Law*>(this)->derive();
            reset();
        }
        return c;
    }

    void reset() noexcept {
        acceleration_.reset();
        out_ = AxisOutput{};
        out_.command = initial_command(params_.limits);
        counters_ = AxisCounters{};
        state_ = Law::initial_state(params_);
    }

    AxisOutput step(const AxisMeasurement& m, const AxisReference& r, double dt) noexcept {
        const AccelerationEstimator saved_acceleration = acceleration_;
        const State saved_state = state_;
        AxisOutput out;  // out_ is the last step's: its saturation decides the anti-windup
        AxisOutput result;  // what the step returns, written from `out` (never read back)
        if (!begin_step(m, r, dt, acceleration_, out, counters_)) {
            out_.status = out.status;  // the last command held
            result = out_;
        } else if (step_stands(static_cast<Law*>(this)->advance(m, out_, out, dt), out)) {
            out_ = out;
            result = out;
        } else {
            reject_overflow(out, saved_acceleration, saved_state);
            result = out_;
        }
        return result;
    }

    const Params& params() const noexcept { return params_; }
    const AxisCounters& counters() const noexcept { return counters_; }

protected:
    AxisBase() noexcept : state_(Law::initial_state(params_)) {}

    // What a law works out once from its parameters (none by default; a law's own derive()
    // hides this one).
    void derive() noexcept {}

    // The rare path: the step's arithmetic left its range, so everything it changed goes back
    // (the last output is held, marked rejected_overflow) and the step counts as rejected.
    void reject_overflow(const AxisOutput& out, const AccelerationEstimator& acceleration,
                                           const State& state) noexcept {
        if (out.saturated) --counters_.saturated;
        ++counters_.rejected;
        out_.status = StepStatus::rejected_overflow;
        acceleration_ = acceleration;
        state_ = state;
    }

    Params params_{};
    AccelerationEstimator acceleration_{};
    AxisOutput out_{};
    AxisCounters counters_{};
    State state_;
};

}  // namespace slflc
