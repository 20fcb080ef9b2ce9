// The UAV outer loop of Section V-A.2: three axis controllers (x -> pitch, y -> roll, z ->
// collective force) combined by eqs. 39-41, in a yaw-aligned frame.
//
// Frames: world z up; the body frame is x forward, y left, z up, so that (eq. 35) positive pitch
// accelerates +x and positive roll accelerates -y. Each axis returns a desired acceleration
// a = r'' + k e - d_hat along its yaw-aligned axis; eqs. 39-41 turn the three into attitude and
// force, with the body-rate terms of eq. 35 (q w - r v, etc.). Eq. 40 as printed repeats the k_v
// term; we use the axis command, whose position term is k_y (y_des - y) (the known typo).
#pragma once

#include <cmath>

#include "slflc/attitude.hpp"
#include "slflc/axis.hpp"
#include "slflc/controller.hpp"

namespace slflc {

struct BodyRateTerms {
    double p = 0.0, q = 0.0, r = 0.0;  // body angular rates (rad/s)
    double u = 0.0, v = 0.0, w = 0.0;  // body velocities (m/s)
};

// Protection of the asin domain: |arg| <= sin(tilt_max) (after limit_total_tilt this only
// guards against rounding; each angle is at most the total tilt).
inline double protected_asin(double arg, double tilt_max, bool& limited) noexcept {
    const double bound = std::sin(tilt_max);
    if (arg > bound) {
        limited = true;
        return tilt_max;
    }
    if (arg < -bound) {
        limited = true;
        return -tilt_max;
    }
    return std::asin(arg);
}

// Total tilt limit, as PX4 applies it (ControlMath::limitTilt, PX4-Autopilot
// src/modules/mc_pos_control/PositionControl/ControlMath.cpp): the angle between the body thrust
// axis and the vertical is at most tilt_max, and the horizontal direction is kept. With eqs.
// 39-40 the horizontal part of gravity in the body axes, g (sin(theta), -sin(phi) cos(theta)),
// is (h_x, -h_y), h_x = q w - r v + a_x, h_y = p w - r u - a_y, and the tilt is asin(|h| / g);
// so h is scaled to |h| <= g sin(tilt_max), its direction kept in the body axes. (The world
// direction of the thrust axis differs from it by a second-order twist on a diagonal.)
// When it limits, the body-rate terms are folded into the returned a_x, a_y and zeroed in
// `terms` (exact, without cancellation); returns true then.
inline bool limit_total_tilt(BodyRateTerms& terms, double& a_x, double& a_y, double g,
                             double tilt_max) noexcept {
    const double h_x = terms.q * terms.w - terms.r * terms.v + a_x;
    const double h_y = terms.p * terms.w - terms.r * terms.u - a_y;
    const double norm = std::hypot(h_x, h_y);
    const double bound = g * std::sin(tilt_max);
    if (!(norm > bound)) return false;
    const double scale = bound / norm;
    a_x = scale * h_x;
    a_y = -scale * h_y;
    terms.p = terms.q = terms.r = 0.0;
    return true;
}

// Eq. 39: theta_des = asin((q w - r v + a_x) / g).
inline double desired_pitch(const BodyRateTerms& b, double a_x, double g, double tilt_max,
                            bool& limited) noexcept {
    return protected_asin((b.q * b.w - b.r * b.v + a_x) / g, tilt_max, limited);
}

// Eq. 40: phi_des = asin((p w - r u - a_y) / (g cos(theta_des))).
inline double desired_roll(const BodyRateTerms& b, double a_y, double pitch_des, double g,
                           double tilt_max, bool& limited) noexcept {
    return protected_asin((b.p * b.w - b.r * b.u - a_y) / (g * std::cos(pitch_des)), tilt_max,
                          limited);
}

// Eq. 41: F_z = m (p v - q u + g cos(phi) cos(theta) + a_z).
inline double desired_force(const BodyRateTerms& b, double a_z, double roll_des, double pitch_des,
                            double mass, double g) noexcept {
    return mass * (b.p * b.v - b.q * b.u + g * std::cos(roll_des) * std::cos(pitch_des) + a_z);
}

inline constexpr double mass_max = 1e4;      // kg
inline constexpr double gravity_max = 100.0;  // m/s^2
inline constexpr double tilt_max_limit = 1.4;  // rad, upper end of tilt_max's range (80 deg)
inline constexpr double thrust_limit_max = 1e6;  // N

struct PositionControllerParams {
    double mass = 1.875;     // the controller's model mass (kg), (0, mass_max]
    double gravity = standard_gravity;  // (0, gravity_max]
    double tilt_max = 0.6109;  // rad (35 deg, as the authors' node): total tilt, (0, 1.4)
    double thrust_min = unset;  // N (NaN: 0), [0, thrust_limit_max]
    double thrust_max = unset;  // N (NaN: no bound), (max(thrust_min, 0), thrust_limit_max]
    bool body_rate_terms = true;
};

inline ConfigCheck check(const PositionControllerParams& p) noexcept {
    if (auto c = require_positive_up_to("mass", p.mass, mass_max); !c) return c;
    if (auto c = require_positive_up_to("gravity", p.gravity, gravity_max); !c) return c;
    if (!(std::isfinite(p.tilt_max) && p.tilt_max > 0.0 && p.tilt_max < tilt_max_limit))
        return config_error("tilt_max", "must be in (0, %g) rad (got %g)", tilt_max_limit,
                            p.tilt_max);
    if (is_set(p.thrust_min))
        if (auto c = require_nonnegative_up_to("thrust_min", p.thrust_min, thrust_limit_max); !c)
            return c;
    if (is_set(p.thrust_max)) {
        const double floor = is_set(p.thrust_min) ? p.thrust_min : 0.0;
        if (!(std::isfinite(p.thrust_max) && p.thrust_max > floor &&
              p.thrust_max <= thrust_limit_max))
            return config_error("thrust_max", "must be in (%g, %g] (above thrust_min) (got %g)",
                                floor, thrust_limit_max, p.thrust_max);
    }
    return {};
}

// The vehicle as the position controller sees it.
struct VehicleEstimate {
    double position[3] = {0, 0, 0};  // world (m)
    double velocity[3] = {0, 0, 0};  // world (m/s)
    double roll = 0, pitch = 0, yaw = 0;  // rad
    double rates[3] = {0, 0, 0};          // body p, q, r (rad/s)
    // measured kinematic acceleration (world, m/s^2), e.g. an accelerometer's specific force
    // rotated to the world and gravity removed; NaN: not measured (the axes then estimate it)
    double acceleration[3] = {unset, unset, unset};
};

struct PositionReference {
    double position[3] = {0, 0, 0};
    double velocity[3] = {0, 0, 0};
    double acceleration[3] = {0, 0, 0};
    double yaw = 0.0;
};

struct AttitudeThrustCommand {
    double roll = 0.0, pitch = 0.0, yaw = 0.0;  // rad
    double thrust = 0.0;                        // N along body z
    bool tilt_limited = false;
    bool thrust_limited = false;
    StepStatus status = StepStatus::ok;
    AxisOutput axis[3];
};

// Why the laws can no longer fly, though the controller still commands: a learnt gain left
// (0, inf), the gains on which eq. 10's feedback stabilises the error (eq. 28 needs k1, k2 > 0),
// or a step would have taken a law's state beyond its declared range (|state| <= state_max,
// rejected as an overflow). The first fault is kept until reset(); the flight ends on it.
enum class LawFault : std::uint8_t {
    none = 0,
    gain_not_positive,   // k1 or k2 of an axis left (0, inf)
    state_out_of_range,  // a step was rejected as an overflow (StepStatus::rejected_overflow)
};

struct LawHealth {
    LawFault fault = LawFault::none;
    int axis = -1;      // 0, 1, 2: the x, y, z axis
    int gain = 0;       // 1: k1, 2: k2 (gain_not_positive)
    double value = 0.0;  // the gain's value (gain_not_positive)

    explicit operator bool() const noexcept { return fault == LawFault::none; }
};

// A gain the feedback of eq. 10 can fly on: in (0, inf) (false for NaN).
inline bool gain_in_domain(double k) noexcept { return k > 0.0 && std::isfinite(k); }

// The health of axis `i` after a step that stood: its gains in (0, inf).
inline LawHealth axis_health(const AxisController& a, int i) noexcept {
    if (!gain_in_domain(a.k1())) return {LawFault::gain_not_positive, i, 1, a.k1()};
    if (!gain_in_domain(a.k2())) return {LawFault::gain_not_positive, i, 2, a.k2()};
    return {};
}

class PositionController {
public:
    // axes: x, y, z laws. On failure nothing changes; the message names the field.
    ConfigCheck configure(const PositionControllerParams& params, const AxisParams& x,
                          const AxisParams& y, const AxisParams& z) noexcept {
        if (auto c = check(params); !c) return c;
        AxisController trial[3];
        const AxisParams* axes[3] = {&x, &y, &z};
        for (int i = 0; i < 3; ++i)
            if (auto c = trial[i].configure(*axes[i]); !c) {
                static const char* names[3] = {"x.", "y.", "z."};
                ConfigCheck named = c;
                std::snprintf(named.field, sizeof named.field, "%s%s", names[i], c.field);
                std::snprintf(named.message, sizeof named.message, "%s%s", names[i], c.message);
                return named;
            }
        params_ = params;
        for (int i = 0; i < 3; ++i) axes_[i] = trial[i];
        reset();
        return {};
    }

    void reset() noexcept {
        for (auto& a : axes_) a.reset();
        last_ = AttitudeThrustCommand{};
        last_.thrust = clamp_thrust(params_.mass * params_.gravity);
        rejected_ = 0;
        health_ = LawHealth{};
    }

    AttitudeThrustCommand update(const VehicleEstimate& est, const PositionReference& ref,
                                 double dt) noexcept {
        // Screen everything first so that a bad input never leaves the axes half-updated.
        const StepStatus screened = screen(est, ref, dt);
        if (screened != StepStatus::ok) {
            ++rejected_;
            last_.status = screened;
            return last_;
        }
        // yaw-aligned frame: rotate world vectors by -yaw
        const double c = std::cos(est.yaw), s = std::sin(est.yaw);
        const auto to_yaw = [c, s](const double v[3], double out[3]) {
            out[0] = c * v[0] + s * v[1];
            out[1] = -s * v[0] + c * v[1];
            out[2] = v[2];
        };
        double p[3], v[3], rp[3], rv[3], ra[3], a[3];
        to_yaw(est.position, p);
        to_yaw(est.acceleration, a);  // NaN where unmeasured (a NaN x or y makes both NaN)
        to_yaw(est.velocity, v);
        to_yaw(ref.position, rp);
        to_yaw(ref.velocity, rv);
        to_yaw(ref.acceleration, ra);

        // An axis may still reject its step (an overflow, or a rotated input beyond
        // input_max): then all three axes are restored, so that none is half-updated.
        AxisController saved[3] = {axes_[0], axes_[1], axes_[2]};
        AttitudeThrustCommand cmd;
        for (int i = 0; i < 3; ++i) {
            cmd.axis[i] = axes_[i].step({p[i], v[i], a[i]}, {rp[i], rv[i], ra[i]}, dt);
            if (cmd.axis[i].status == StepStatus::rejected_overflow && health_)
                health_ = {LawFault::state_out_of_range, i, 0, 0.0};
            if (cmd.axis[i].status != StepStatus::ok) return reject(saved, cmd.axis[i].status);
        }
        const BodyRateTerms b = params_.body_rate_terms ? body_terms(est) : BodyRateTerms{};
        const double g = params_.gravity;
        BodyRateTerms tilt_terms = b;
        double a_x = cmd.axis[0].command, a_y = cmd.axis[1].command;
        cmd.tilt_limited = limit_total_tilt(tilt_terms, a_x, a_y, g, params_.tilt_max);
        cmd.pitch = desired_pitch(tilt_terms, a_x, g, params_.tilt_max, cmd.tilt_limited);
        cmd.roll = desired_roll(tilt_terms, a_y, cmd.pitch, g, params_.tilt_max,
                                cmd.tilt_limited);
        const double force = desired_force(b, cmd.axis[2].command, cmd.roll, cmd.pitch,
                                           params_.mass, g);
        cmd.thrust = clamp_thrust(force);
        cmd.thrust_limited = cmd.thrust != force;
        cmd.yaw = ref.yaw;
        if (!(std::isfinite(cmd.pitch) && std::isfinite(cmd.roll) && std::isfinite(force)))
            return reject(saved, StepStatus::rejected_overflow);
        cmd.status = StepStatus::ok;
        last_ = cmd;
        for (int i = 0; i < 3 && health_; ++i) health_ = axis_health(axes_[i], i);
        return cmd;
    }

    const AxisController& axis(int i) const noexcept { return axes_[i]; }
    const PositionControllerParams& params() const noexcept { return params_; }
    std::uint64_t rejected() const noexcept { return rejected_; }
    // The first fault of the laws since configure() or reset() (true when there is none).
    const LawHealth& health() const noexcept { return health_; }

private:
    double clamp_thrust(double force) const noexcept {
        return clamp_to(force, is_set(params_.thrust_min) ? params_.thrust_min : 0.0,
                        params_.thrust_max);
    }

    AttitudeThrustCommand reject(const AxisController (&saved)[3], StepStatus status) noexcept {
        for (int i = 0; i < 3; ++i) axes_[i] = saved[i];
        ++rejected_;
        last_.status = status;
        return last_;
    }

    // Finite and within +-input_max.
    static bool finite3(const double v[3]) noexcept {
        return in_input_range(v[0]) && in_input_range(v[1]) && in_input_range(v[2]);
    }

    // Each NaN (unmeasured) or finite and within +-input_max.
    static bool unset_or_in_range(const double v[3]) noexcept {
        for (int i = 0; i < 3; ++i)
            if (!std::isnan(v[i]) && !in_input_range(v[i])) return false;
        return true;
    }

    static StepStatus screen(const VehicleEstimate& est, const PositionReference& ref,
                             double dt) noexcept {
        if (!in_dt_range(dt)) return StepStatus::rejected_dt;
        if (!(finite3(est.position) && finite3(est.velocity) && finite3(est.rates) &&
              unset_or_in_range(est.acceleration) &&
              in_input_range(est.roll) && in_input_range(est.pitch) && in_input_range(est.yaw)))
            return StepStatus::rejected_measurement;
        if (!(finite3(ref.position) && finite3(ref.velocity) && finite3(ref.acceleration) &&
              in_input_range(ref.yaw)))
            return StepStatus::rejected_reference;
        return StepStatus::ok;
    }

    static BodyRateTerms body_terms(const VehicleEstimate& est) noexcept {
        // body velocity = R^T v_world with R = Rz(yaw) Ry(pitch) Rx(roll)
        const double cr = std::cos(est.roll), sr = std::sin(est.roll);
        const double cp = std::cos(est.pitch), sp = std::sin(est.pitch);
        const double cy = std::cos(est.yaw), sy = std::sin(est.yaw);
        const double vx = cy * est.velocity[0] + sy * est.velocity[1];
        const double vy = -sy * est.velocity[0] + cy * est.velocity[1];
        const double vz = est.velocity[2];
        BodyRateTerms b;
        b.p = est.rates[0];
        b.q = est.rates[1];
        b.r = est.rates[2];
        b.u = cp * vx - sp * vz;
        b.v = sr * sp * vx + cr * vy + sr * cp * vz;
        b.w = cr * sp * vx - sr * vy + cr * cp * vz;
        return b;
    }

    PositionControllerParams params_{};
    AxisController axes_[3];
    AttitudeThrustCommand last_{};
    std::uint64_t rejected_ = 0;
    LawHealth health_{};
};

}  // namespace slflc
