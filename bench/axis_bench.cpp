// C++ benchmark of one SL-FLC axis update: prints {"axis_step_ns": ...}.
#include <cstdio>
#include <cstdlib>

#include "slflc/sim/timing.hpp"

int main(int argc, char** argv) {
    const long steps = argc > 1 ? std::atol(argv[1]) : 5000000;
    slflc::sim::time_slflc_axis_step(steps / 10);  // warm-up
    std::printf("{\"axis_step_ns\": %.2f, \"steps\": %ld}\n",
                slflc::sim::time_slflc_axis_step(steps), steps);
    return 0;
}
