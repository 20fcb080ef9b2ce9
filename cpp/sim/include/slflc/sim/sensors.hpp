// Motion capture (position and attitude at a fixed rate with noise and latency), the velocity
// estimate from its filtered derivative, and a rate gyro.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

#include "slflc/sim/random.hpp"

#include "slflc/sim/tricopter.hpp"
#include "slflc/sim/vec.hpp"

namespace slflc::sim {

struct MotionCaptureParams {
    double rate_hz = 240.0;            // OptiTrack cameras at 240 FPS
    double position_noise = 0.0002;    // m, standard deviation per axis
    double attitude_noise = 0.002;     // rad, per angle
    double latency = 0.008;            // s, from exposure to the controller
    double velocity_filter_tau = 0.03; // s, low-pass on the differenced positions
    double gyro_noise = 0.01;          // rad/s
    double fault_probability = 0.0;    // chance that a sample arrives as NaN (fault injection)
};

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
    static constexpr int capacity = 64;

    MotionCapture(const MotionCaptureParams& p, std::uint64_t seed) : p_(p), rng_(seed) {}

    double period() const noexcept { return 1.0 / p_.rate_hz; }

    // Take a sample of the true state at time t (called at rate_hz).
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
            if (finite && has_last_) {
                const double dt = m.time - last_.time;
                const Vec3 raw = (m.position - last_.position) * (1.0 / dt);
                const double blend = p_.velocity_filter_tau > 0
                                         ? 1.0 - std::exp(-dt / p_.velocity_filter_tau)
                                         : 1.0;
                velocity_ += (raw - velocity_) * blend;
            }
            if (finite) {
                last_ = m;
                has_last_ = true;
            }
            estimate_.position = m.position;
            estimate_.attitude = m.attitude;
            estimate_.velocity = velocity_;
            estimate_.valid = true;
        }
        return estimate_;
    }

    Vec3 gyro(const Vec3& rates) noexcept {
        return {rates.x + noise(p_.gyro_noise), rates.y + noise(p_.gyro_noise),
                rates.z + noise(p_.gyro_noise)};
    }

    // Start the velocity filter at rest at a known position (the vehicle is already hovering).
    void initialise(const Vec3& position) noexcept {
        last_ = {-1.0, position, {}};
        has_last_ = false;
        velocity_ = {};
        estimate_ = {position, {}, {}, true};
    }

    std::uint64_t faults() const noexcept { return faults_; }

private:
    double noise(double sigma) noexcept { return sigma > 0 ? sigma * rng_.normal() : 0.0; }

    MotionCaptureParams p_;
    Random rng_;
    MocapSample buffer_[capacity];
    int head_ = 0, count_ = 0;
    MocapSample last_{};
    bool has_last_ = false;
    Vec3 velocity_{};
    MocapEstimate estimate_{};
    std::uint64_t faults_ = 0;
};

}  // namespace slflc::sim
