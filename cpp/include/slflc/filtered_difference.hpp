// The first-order low-passed backward difference, written once: every derivative the project
// estimates from samples uses it -- each axis' x2' (the acceleration estimate of eq. 12), the
// footnote-2 set-point filter, the motion-capture velocity and the attitude loop's D term.
//
//     y_k = y_{k-1} + (1 - exp(-dt / tau)) ((x_k - x_{k-1}) / dt - y_{k-1})
//
// with y taken as the raw difference when the filter has no value yet or tau = 0.
#pragma once

#include <cmath>

namespace slflc {

// The gain of one step of a first-order low-pass of time constant tau (1: no filtering).
inline double low_pass_blend(double dt, double tau) noexcept {
    return tau > 0.0 ? 1.0 - std::exp(-dt / tau) : 1.0;
}

// (x - previous) / dt; vectors multiply by 1 / dt (one division for all components).
inline double difference_quotient(double x, double previous, double dt) noexcept {
    return (x - previous) / dt;
}
template <class T>
T difference_quotient(const T& x, const T& previous, double dt) noexcept {
    return (x - previous) * (1.0 / dt);
}

template <class T>
class FilteredDifference {
public:
    // Forget the samples and the value.
    void reset() noexcept {
        has_previous_ = false;
        has_value_ = false;
        value_ = T{};
    }

    // Start the filter's value at `value` (else the first difference is taken raw).
    void seed(const T& value) noexcept {
        value_ = value;
        has_value_ = true;
    }

    // Take the sample x, dt after the previous one, with the step gain `blend`
    // (low_pass_blend). Returns false for the first sample, which has nothing to difference.
    bool update(const T& x, double dt, double blend) noexcept {
        if (!has_previous_) {
            previous_ = x;
            has_previous_ = true;
            return false;
        }
        const T raw = difference_quotient(x, previous_, dt);
        if (has_value_ && blend < 1.0)
            value_ += (raw - value_) * blend;
        else
            value_ = raw;
        has_value_ = true;
        previous_ = x;
        return true;
    }

    // Set the value outright (a measured derivative replaces the estimate).
    void assign(const T& value) noexcept {
        value_ = value;
        has_value_ = true;
    }
    // Take x as the previous sample without differencing it.
    void hold(const T& x) noexcept {
        previous_ = x;
        has_previous_ = true;
    }

    bool valid() const noexcept { return has_value_; }
    const T& value() const noexcept { return value_; }

private:
    T previous_{};
    T value_{};
    bool has_previous_ = false;
    bool has_value_ = false;
};

}  // namespace slflc
