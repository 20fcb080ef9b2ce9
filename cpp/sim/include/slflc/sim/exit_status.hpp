// Why a simulated run ended: one enum for every simulation, with the words of the run's
// exit_status text giving the detail ("crashed: hit the ground at t = 3.2 s").
#pragma once

#include <cstdint>

namespace slflc::sim {

enum class ExitStatus : std::uint8_t {
    running = 0,
    completed,              // reached its end time
    crashed,                // hit the ground
    diverged,               // the state left its plausible range
    invalid_configuration,  // refused before it started
};

}  // namespace slflc::sim
