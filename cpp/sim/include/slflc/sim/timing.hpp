// Timing loops for the benchmarks (bench/ and `slflc bench`), kept in C++ so that the figures
// measure the core and not the caller.
#pragma once

#include <chrono>
#include <cmath>

#include "slflc/slflc_axis.hpp"

namespace slflc::sim {

// Mean wall time of one SlflcAxis::step, in nanoseconds, over `steps` steps on a slowly varying
// measurement (so that every step learns and nothing is optimised away).
inline double time_slflc_axis_step(long steps) {
    SlflcParams p;
    p.k1_des = 25;
    p.k2_des = 10;
    p.k1_initial = 9;
    p.k2_initial = 3;
    p.alpha1 = p.alpha2 = 0.75;
    p.alpha_d = 3;
    SlflcAxis axis;
    axis.configure(p);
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
