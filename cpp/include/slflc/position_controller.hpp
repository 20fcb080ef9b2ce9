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

#include "slflc/axis.hpp"
#include "slflc/controller.hpp"

namespace slflc {

struct BodyRateTerms {
    double p = 0.0, q = 0.0, r = 0.0;  // body angular rates (rad/s)
    double u = 0.0, v = 0.0, w = 0.0;  // body velocities (m/s)
};

// Protection of the asin domain: |arg| <= sin(tilt_max).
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

struct PositionControllerParams {
    double mass = 1.875;     // the controller's model mass (kg)
    double gravity = 9.81;
    double tilt_max = 0.6109;  // rad (35 deg, as the authors' node)
    double thrust_min = unset;  // N (NaN: 0)
    double thrust_max = unset;  // N (NaN: no bound)
    bool body_rate_terms = true;
};

inline ConfigCheck check(const PositionControllerParams& p) noexcept {
    if (auto c = require_positive("mass", p.mass); !c) return c;
    if (auto c = require_positive("gravity", p.gravity); !c) return c;
    if (!(std::isfinite(p.tilt_max) && p.tilt_max > 0.0 && p.tilt_max < 1.4))
        return config_error("tilt_max", "must be in (0, 1.4) rad (got %g)", p.tilt_max);
    if (is_set(p.thrust_min))
        if (auto c = require_nonnegative("thrust_min", p.thrust_min); !c) return c;
    return require_bounds("thrust_min", p.thrust_min, "thrust_max", p.thrust_max);
}

// The vehicle as the position controller sees it.
struct VehicleEstimate {
    double position[3] = {0, 0, 0};  // world (m)
    double velocity[3] = {0, 0, 0};  // world (m/s)
    double roll = 0, pitch = 0, yaw = 0;  // rad
    double rates[3] = {0, 0, 0};          // body p, q, r (rad/s)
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
        last_.thrust = params_.mass * params_.gravity;
        rejected_ = 0;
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
        double p[3], v[3], rp[3], rv[3], ra[3];
        to_yaw(est.position, p);
        to_yaw(est.velocity, v);
        to_yaw(ref.position, rp);
        to_yaw(ref.velocity, rv);
        to_yaw(ref.acceleration, ra);

        AttitudeThrustCommand cmd;
        for (int i = 0; i < 3; ++i) {
            cmd.axis[i] = axes_[i].step({p[i], v[i]}, {rp[i], rv[i], ra[i]}, dt);
        }
        const BodyRateTerms b = params_.body_rate_terms ? body_terms(est) : BodyRateTerms{};
        const double g = params_.gravity;
        cmd.pitch = desired_pitch(b, cmd.axis[0].command, g, params_.tilt_max, cmd.tilt_limited);
        cmd.roll = desired_roll(b, cmd.axis[1].command, cmd.pitch, g, params_.tilt_max,
                                cmd.tilt_limited);
        const double force = desired_force(b, cmd.axis[2].command, cmd.roll, cmd.pitch,
                                           params_.mass, g);
        cmd.thrust = clamp_to(force, is_set(params_.thrust_min) ? params_.thrust_min : 0.0,
                              params_.thrust_max);
        cmd.thrust_limited = cmd.thrust != force;
        cmd.yaw = ref.yaw;
        cmd.status = StepStatus::ok;
        last_ = cmd;
        return cmd;
    }

    const AxisController& axis(int i) const noexcept { return axes_[i]; }
    const PositionControllerParams& params() const noexcept { return params_; }
    std::uint64_t rejected() const noexcept { return rejected_; }

private:
    static bool finite3(const double v[3]) noexcept {
        return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
    }

    static StepStatus screen(const VehicleEstimate& est, const PositionReference& ref,
                             double dt) noexcept {
        if (!(std::isfinite(dt) && dt > 0.0)) return StepStatus::rejected_dt;
        if (!(finite3(est.position) && finite3(est.velocity) && finite3(est.rates) &&
              std::isfinite(est.roll) && std::isfinite(est.pitch) && std::isfinite(est.yaw)))
            return StepStatus::rejected_measurement;
        if (!(finite3(ref.position) && finite3(ref.velocity) && finite3(ref.acceleration) &&
              std::isfinite(ref.yaw)))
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
};

}  // namespace slflc
