// A Pixhawk-style low-level controller: quaternion attitude P feeding a body-rate PID, whose
// output angular acceleration becomes a torque through the model inertia (plus omega x J omega).
#pragma once

#include <algorithm>
#include <cmath>

#include "slflc/filtered_difference.hpp"
#include "slflc/sim/vec.hpp"

namespace slflc::sim {

struct AttitudeControllerParams {
    Vec3 attitude_p{6.5, 6.5, 2.8};   // 1/s (PX4 MC_ROLL_P, MC_PITCH_P, MC_YAW_P)
    Vec3 rate_p{18.0, 18.0, 8.0};     // 1/s       (on angular acceleration)
    Vec3 rate_i{12.0, 12.0, 4.0};     // 1/s^2
    Vec3 rate_d{0.15, 0.15, 0.0};     // -         (on measured rate, filtered)
    Vec3 rate_max{3.8, 3.8, 2.0};     // rad/s
    double integrator_limit = 4.0;    // rad/s^2 per axis
    double derivative_tau = 0.005;    // s
};

class AttitudeController {
public:
    // roll_bias, pitch_bias: the autopilot's level-calibration error (rad): it holds the commanded
    // roll and pitch plus these, as a real vehicle's hover trim.
    explicit AttitudeController(const AttitudeControllerParams& p = {},
                                const Vec3& inertia = {0.028, 0.034, 0.055}, double roll_bias = 0.0,
                                double pitch_bias = 0.0)
        : p_(p), inertia_(inertia), roll_bias_(roll_bias), pitch_bias_(pitch_bias) {}

    void reset() noexcept {
        integral_ = {};
        rate_derivative_.reset();
        rate_derivative_.seed({});
    }

    // Returns the body torque (N m) that tracks (roll, pitch, yaw) from attitude q and gyro rates.
    Vec3 update(const Quat& q, const Vec3& rates, double roll, double pitch, double yaw,
                double dt) noexcept {
        if (roll != last_sp_[0] || pitch != last_sp_[1] || yaw != last_sp_[2]) {
            // the set-point changes at the position rate only: convert it once
            target_ = quaternion_from_euler(roll + roll_bias_, pitch + pitch_bias_, yaw);
            last_sp_[0] = roll;
            last_sp_[1] = pitch;
            last_sp_[2] = yaw;
        }
        Quat e = conjugate(q) * target_;  // rotation from the current to the desired attitude
        if (e.w < 0) e = {-e.w, -e.x, -e.y, -e.z};
        const Vec3 rotation{2.0 * e.x, 2.0 * e.y, 2.0 * e.z};
        Vec3 rate_sp = hadamard(p_.attitude_p, rotation);
        rate_sp = {std::clamp(rate_sp.x, -p_.rate_max.x, p_.rate_max.x),
                   std::clamp(rate_sp.y, -p_.rate_max.y, p_.rate_max.y),
                   std::clamp(rate_sp.z, -p_.rate_max.z, p_.rate_max.z)};
        const Vec3 error = rate_sp - rates;
        if (dt != blend_dt_) {  // the loop runs at a fixed rate: one exp per rate change
            blend_dt_ = dt;
            blend_ = low_pass_blend(dt, p_.derivative_tau);
        }
        rate_derivative_.update(rates, dt, blend_);
        const double lim = p_.integrator_limit;
        integral_ += hadamard(p_.rate_i, error) * dt;
        integral_ = {std::clamp(integral_.x, -lim, lim), std::clamp(integral_.y, -lim, lim),
                     std::clamp(integral_.z, -lim, lim)};
        const Vec3 alpha =
            hadamard(p_.rate_p, error) + integral_ - hadamard(p_.rate_d, rate_derivative_.value());
        return hadamard(inertia_, alpha) + cross(rates, hadamard(inertia_, rates));
    }

    const AttitudeControllerParams& params() const noexcept { return p_; }

private:
    AttitudeControllerParams p_;
    Vec3 inertia_;
    double roll_bias_, pitch_bias_;
    double last_sp_[3] = {1e300, 1e300, 1e300};
    double blend_dt_ = -1.0, blend_ = 1.0;
    Quat target_{};
    Vec3 integral_{};
    FilteredDifference<Vec3> rate_derivative_ = started_at_rest();  // of the gyro rates

    static FilteredDifference<Vec3> started_at_rest() noexcept {
        FilteredDifference<Vec3> f;
        f.seed({});
        return f;
    }
};

}  // namespace slflc::sim
