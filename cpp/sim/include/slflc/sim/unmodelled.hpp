// What the real vehicle has that the idealised simulation leaves out (issue: calibration to real
// flight): the offboard path's transport delay and jitter between the position controller and
// the attitude loop, an attitude loop of finite bandwidth acting on a delayed estimate, frame
// vibration on the gyro and in the velocity estimate, motion-capture dropouts, thrust lost as the
// battery discharges and rotors that do not match. Each defaults to off, and off draws no random
// number, so the idealised flights are unchanged to the bit.
#pragma once

#include <cmath>
#include <cstdint>

#include "slflc/sim/parameters.hpp"
#include "slflc/sim/random.hpp"
#include "slflc/sim/vec.hpp"

namespace slflc::sim {

// Ranges: at 1 rad/s of gyro vibration FLC and SL-FLC still fly the 8-shape (1.5 diverges).
#define SLFLC_UNMODELLED_PARAMETERS(P)                                                           \
    P(double, setpoint_delay, 0.0, 0.5, closed, "s",                                             \
      "transport delay of each set-point from the position controller to the attitude loop", 0.0) \
    P(double, setpoint_jitter, 0.0, 0.05, closed, "s",                                           \
      "extra delay of each set-point, uniform in [0, jitter] (order kept)", 0.0)                 \
    P(double, attitude_time_constant, 0.0, 0.5, closed, "s",                                     \
      "first-order lag of the attitude loop's set-point (its finite bandwidth)", 0.0)            \
    P(double, attitude_delay, 0.0, 0.05, closed, "s",                                            \
      "age of the attitude and rates the attitude loop acts on", 0.0)                            \
    P(double, gyro_vibration, 0.0, 1.0, closed, "rad/s",                                         \
      "frame vibration on the gyro: Gauss-Markov, 5 ms correlation, standard deviation", 0.0)    \
    P(double, level_wander, 0.0, 0.1, closed, "rad",                                             \
      "slowly varying level error of the autopilot's attitude estimate (vibration through its "  \
      "accelerometers): Gauss-Markov, standard deviation per axis", 0.0)                         \
    P(double, level_wander_time, 0.05, 60.0, closed, "s", "its correlation time", 2.0)           \
    P(double, velocity_noise, 0.0, 1.0, closed, "m/s",                                           \
      "noise in the velocity estimate the position controller reads (standard deviation)", 0.0)   \
    P(double, velocity_noise_bandwidth, 0.0, 1000.0, closed, "Hz",                               \
      "its bandwidth: first-order Gauss-Markov of this corner frequency, as an EKF's velocity "  \
      "(0: white, a new draw per read, as motion capture's)", 0.0)                               \
    P(double, dropout_rate, 0.0, 10.0, closed, "1/s", "motion-capture dropouts per second", 0.0)  \
    P(double, dropout_duration, 0.0, 0.5, closed, "s", "length of each dropout", 0.1)             \
    P(double, thrust_loss_per_minute, 0.0, 0.2, closed, "1/min",                                 \
      "fraction of every rotor's thrust lost per minute of flight (battery discharge)", 0.0)     \
    P(Vec3, rotor_thrust_mismatch, -0.2, 0.2, closed, "",                                        \
      "relative thrust error of rotors 1, 2 and 3 against the model", 0.0, 0.0, 0.0)
SLFLC_PARAMETER_STRUCT(UnmodelledDynamics, "unmodelled", SLFLC_UNMODELLED_PARAMETERS)

inline constexpr double vibration_correlation_time = 0.005;  // s
inline constexpr double battery_thrust_floor = 0.5;          // of the full thrust

// Largest delays the fixed buffers below hold, checked with the flight's rates.
inline constexpr int setpoint_capacity = 512;
inline constexpr int attitude_delay_capacity = 1024;

// The thrust factor of rotor i at time t: mismatch and battery discharge.
inline double unmodelled_thrust_factor(const UnmodelledDynamics& u, int rotor, double t) noexcept {
    const double mismatch = rotor == 0   ? u.rotor_thrust_mismatch.x
                            : rotor == 1 ? u.rotor_thrust_mismatch.y
                            : rotor == 2 ? u.rotor_thrust_mismatch.z
                                         : 0.0;
    const double battery = std::fmax(battery_thrust_floor, 1.0 - u.thrust_loss_per_minute * t / 60.0);
    return (1.0 + mismatch) * battery;
}

inline bool changes_thrust(const UnmodelledDynamics& u) noexcept {
    return u.thrust_loss_per_minute > 0.0 || u.rotor_thrust_mismatch.x != 0.0 ||
           u.rotor_thrust_mismatch.y != 0.0 || u.rotor_thrust_mismatch.z != 0.0;
}

// A FIFO of values that come due at given times: the offboard link's set-points.
template <class T, int Capacity>
class DelayLine {
public:
    void push(double due, const T& value) noexcept {
        if (count_ > 0 && due < last_due_) due = last_due_;  // in order: a link does not reorder
        last_due_ = due;
        if (count_ == Capacity) {  // full (the checks keep it from happening): drop the oldest
            head_ = (head_ + 1) % Capacity;
            --count_;
        }
        items_[(head_ + count_) % Capacity] = {due, value};
        ++count_;
    }
    // The newest value due by t, if any came due since the last call.
    bool pop_due(double t, T& out) noexcept {
        bool any = false;
        while (count_ > 0 && items_[head_].due <= t + 1e-12) {
            out = items_[head_].value;
            head_ = (head_ + 1) % Capacity;
            --count_;
            any = true;
        }
        return any;
    }
    void clear() noexcept { head_ = count_ = 0; }

private:
    struct Item {
        double due;
        T value;
    };
    Item items_[Capacity] = {};
    int head_ = 0, count_ = 0;
    double last_due_ = 0.0;
};

// A first-order Gauss-Markov process per axis (standard deviation sigma, correlation time tc):
// the vibration on the gyro, the wander of the autopilot's level.
class Vibration {
public:
    Vibration(double sigma, std::uint64_t seed, double tc = vibration_correlation_time)
        : sigma_(sigma), tc_(tc), rng_(seed) {}
    Vec3 update(double dt) noexcept {
        if (!(sigma_ > 0.0)) return {};
        const double a = std::exp(-dt / tc_);
        const double b = sigma_ * std::sqrt(1.0 - a * a);
        state_ = {a * state_.x + b * rng_.normal(), a * state_.y + b * rng_.normal(),
                  a * state_.z + b * rng_.normal()};
        return state_;
    }
    const Vec3& value() const noexcept { return state_; }

private:
    double sigma_, tc_;
    Random rng_;
    Vec3 state_{};
};

}  // namespace slflc::sim
