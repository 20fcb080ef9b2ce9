// The per-step path of the core allocates nothing: every global allocation is counted while the
// controllers step.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "slflc/sim/second_order.hpp"
#include "slflc/slflc.hpp"

namespace {
std::atomic<long> allocations{0};
}

// The replacements pair malloc with free, as the standard allows. GCC 12 at -O2 (with the
// sanitizers) sees free() on a pointer that "came from operator new" and warns
// -Wmismatched-new-delete: a false positive for replaced global operators.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

void* operator new(std::size_t size) {
    ++allocations;
    if (void* p = std::malloc(size ? size : 1)) return p;
    throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace {

TEST(NoAllocation, AxisAndOuterLoopStepsAllocateNothing) {
    slflc::SlflcAxis axis;
    ASSERT_TRUE(axis.configure(slflc::sim::section_iv_slflc_params()).ok);
    slflc::PositionController outer;
    ASSERT_TRUE(outer.configure({}, slflc::sim::section_iv_slflc_params(), slflc::FlcParams{},
                                slflc::DobFlcParams{})
                    .ok);
    // the baselines (not in the paper), on an outer loop of their own (INDI with a measured acceleration)
    slflc::PositionController baselines;
    slflc::IndiParams indi;
    ASSERT_TRUE(baselines
                    .configure({}, slflc::pid_equivalent_of(slflc::sim::section_iv_slflc_params()),
                               slflc::L1Params{}, indi)
                    .ok);
    slflc::VehicleEstimate est;
    slflc::PositionReference ref;
    const long before = allocations.load();
    double sink = 0;
    for (int i = 0; i < 10000; ++i) {
        sink += axis.step({0.001 * i, 0.1}, {}, 0.01).command;
        est.position[0] = 0.0001 * i;
        sink += outer.update(est, ref, 0.01).thrust;
        est.acceleration[0] = est.acceleration[1] = est.acceleration[2] = 0.01 * (i % 7);
        sink += baselines.update(est, ref, 0.01).thrust;
        est.acceleration[0] = est.acceleration[1] = est.acceleration[2] = slflc::unset;
        sink += axis.step({std::nan(""), 0.0}, {}, 0.01).command;  // rejected steps too
    }
    EXPECT_EQ(allocations.load() - before, 0);
    EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
