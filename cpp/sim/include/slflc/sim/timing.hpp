// Timing loops for the benchmarks (bench/ and `slflc bench`), kept in C++ so that the figures
// measure the core and not the caller.
#pragma once

#include <chrono>
#include <cmath>

#include "slflc/sim/second_order.hpp"

namespace slflc::sim {

// Mean wall time of one SlflcAxis::step, in nanoseconds, over `steps` steps on a slowly varying
// measurement (so that every step learns and nothing is optimised away).
inline double time_slflc_axis_step(long steps) {
    SlflcAxis axis;
    axis.configure(section_iv_slflc_params());
    volatile double sink = 0.0;
    const auto start = std::chrono::steady_clock::now();
    for (long i = 0; i < steps; ++i) {
        // a cheap triangle-like measurement: position ramps within [-0.5, 0.5)
        const double position = 1e-5 * static_cast<double>(i % 100000) - 0.5;
        const AxisOutput out = axis.step({position, 1e-3 * static_cast<double>(i & 1023)}, {}, 0.01);
        sink = sink + out.command;
    }
    const auto stop = std::chrono::steady_clock::now();
    (void)sink;
    return std::chrono::duration<double, std::nano>(stop - start).count() / steps;
}

}  // namespace slflc::sim
