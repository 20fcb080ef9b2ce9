// Motion capture (position and attitude at a fixed rate with noise and latency), the velocity
// estimate from its filtered derivative, a rate gyro, and an accelerometer.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

#include "slflc/filtered_difference.hpp"
#include "slflc/sim/random.hpp"

#include "slflc/sim/tricopter.hpp"
#include "slflc/sim/vec.hpp"

namespace slflc::sim {

// OptiTrack cameras at 240 FPS with sub-millimetre noise; the velocity is the low-passed
// difference of the positions.
#define SLFLC_MOTION_CAPTURE_PARAMETERS(P)                                                        \
    P(double, mocap_rate_hz, 10.0, 1000.0, closed, "Hz", "motion-capture frame rate", 240.0)      \
    P(double, position_noise, 0.0, 0.5, closed, "m", "standard deviation per axis", 0.0002)       \
    P(double, attitude_noise, 0.0, 0.5, closed, "rad", "standard deviation per angle", 0.002)     \
    P(double, latency, 0.0, 0.2, closed, "s", "from exposure to the controller", 0.008)           \
    P(double, velocity_filter_tau, 0.0, 1.0, closed, "s", "low-pass on the differenced positions", \
      0.03)                                                                                       \
    P(double, gyro_noise, 0.0, 1.0, closed, "rad/s", "rate-gyro noise", 0.01)                     \
    P(double, fault_probability, 0.0, 1.0, closed, "", "chance that a sample arrives as NaN", 0.0) \
    P(double, accelerometer_noise, 0.0, 10.0, closed, "m/s^2",                                   \
      "accelerometer noise per axis (read only by laws that fly on it: INDI)", 0.05)             \
    P(Vec3, accelerometer_bias, -10.0, 10.0, closed, "m/s^2", "accelerometer bias (body axes)",   \
      0.0, 0.0, 0.0)
SLFLC_PARAMETER_STRUCT(MotionCaptureParams, "sensors", SLFLC_MOTION_CAPTURE_PARAMETERS)

struct MocapSample {
    double time = 0.0;
    Vec3 position{};
    Euler attitude{};
};

struct MocapEstimate {
    Vec3 position{};
    Vec3 velocity{};
    Euler attitude{};
    bool valid = false;  // at least one sample delivered
};

class MotionCapture {
public:
    // holds latency_max * rate_max = 0.2 s * 1000 Hz of samples in flight, and then some
    static constexpr int capacity = 256;

    // The accelerometer draws from a stream of its own, so that reading it changes no other.
    MotionCapture(const MotionCaptureParams& p, std::uint64_t seed)
        : p_(p), rng_(seed), accelerometer_rng_(seed ^ 0xD1B54A32D192ED03ull) {
        velocity_.seed({});  // the velocity filter starts at rest
    }

    // Take a sample of the true state at time t (called at mocap_rate_hz).
    void capture(double t, const TricopterState& s) noexcept {
        MocapSample m;
        m.time = t;
        const Euler e = to_euler(s.attitude);
        m.position = {s.position.x + noise(p_.position_noise), s.position.y + noise(p_.position_noise),
                      s.position.z + noise(p_.position_noise)};
        m.attitude = {e.roll + noise(p_.attitude_noise), e.pitch + noise(p_.attitude_noise),
                      e.yaw + noise(p_.attitude_noise)};
        if (p_.fault_probability > 0.0 && rng_.uniform() < p_.fault_probability) {
            m.position.x = std::numeric_limits<double>::quiet_NaN();
            ++faults_;
        }
        buffer_[(head_ + count_) % capacity] = m;
        if (count_ < capacity) ++count_;
        else head_ = (head_ + 1) % capacity;
    }

    // Deliver every sample older than the latency; returns the current estimate. A non-finite
    // sample is passed on (the controller must reject it) but never enters the velocity filter.
    const MocapEstimate& deliver(double t) noexcept {
        while (count_ > 0 && buffer_[head_].time + p_.latency <= t + 1e-12) {
            const MocapSample& m = buffer_[head_];
            head_ = (head_ + 1) % capacity;
            --count_;
            const bool finite = std::isfinite(m.position.x) && std::isfinite(m.position.y) &&
                                std::isfinite(m.position.z);
            if (finite) {
                const double dt = m.time - last_time_;
                velocity_.update(m.position, dt, blend(dt));
                last_time_ = m.time;
            }
            estimate_.position = m.position;
            estimate_.attitude = m.attitude;
            estimate_.velocity = velocity_.value();
            estimate_.valid = true;
        }
        return estimate_;
    }

    Vec3 gyro(const Vec3& rates) noexcept {
        return {rates.x + noise(p_.gyro_noise), rates.y + noise(p_.gyro_noise),
                rates.z + noise(p_.gyro_noise)};
    }

    // The accelerometer as the autopilot uses it: the specific force rotated to the world with
    // gravity removed, i.e. the kinematic acceleration `acceleration` (world) plus the body-axis
    // bias rotated by the attitude, plus white noise on each world axis.
    Vec3 accelerometer(const Vec3& acceleration, const Quaternion& attitude) noexcept {
        const Vec3 bias = rotate(attitude, p_.accelerometer_bias);
        const double sigma = p_.accelerometer_noise;
        const auto n = [&]() { return sigma > 0 ? sigma * accelerometer_rng_.normal() : 0.0; };
        const double nx = n(), ny = n(), nz = n();
        return {acceleration.x + bias.x + nx, acceleration.y + bias.y + ny,
                acceleration.z + bias.z + nz};
    }

    // Start the velocity filter at a known position, velocity and attitude (at rest by default:
    // the vehicle is already hovering).
    void initialise(const Vec3& position, const Vec3& velocity = {}, const Euler& attitude = {}) noexcept {
        last_time_ = -1.0;
        velocity_.reset();
        velocity_.seed(velocity);
        estimate_ = {position, velocity, attitude, true};
    }

    std::uint64_t faults() const noexcept { return faults_; }

private:
    double noise(double sigma) noexcept { return sigma > 0 ? sigma * rng_.normal() : 0.0; }

    // low_pass_blend(dt, velocity_filter_tau), worked out again only when dt changes (the
    // frames come at a fixed rate: one exp per interval, not one per frame)
    double blend(double dt) noexcept {
        if (!(dt == blend_dt_)) {
            blend_dt_ = dt;
            blend_ = low_pass_blend(dt, p_.velocity_filter_tau);
        }
        return blend_;
    }

    MotionCaptureParams p_;
    Random rng_;
    Random accelerometer_rng_;
    MocapSample buffer_[capacity];
    int head_ = 0, count_ = 0;
    double last_time_ = -1.0;                // of the last finite sample
    double blend_dt_ = std::numeric_limits<double>::quiet_NaN(), blend_ = 1.0;
    FilteredDifference<Vec3> velocity_{};  // of the finite samples' positions
    MocapEstimate estimate_{};
    std::uint64_t faults_ = 0;
};

}  // namespace slflc::sim
