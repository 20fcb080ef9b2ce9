// Compiled with -fno-exceptions -fno-rtti (see CMakeLists.txt): the core builds for a flight
// computer that has neither.
#include "slflc/slflc.hpp"

double slflc_core_builds_without_exceptions() {
    slflc::PositionController c;
    c.configure({}, slflc::SlflcParams{}, slflc::FlcIParams{}, slflc::DobFlcParams{});
    return c.update({}, {}, 0.01).thrust;
}
