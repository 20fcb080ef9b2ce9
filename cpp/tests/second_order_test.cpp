// The Section IV study: behaviour the theory predicts for each law on the plant of eq. 33.
#include <gtest/gtest.h>

#include <cmath>

#include "slflc/sim/second_order.hpp"

namespace {

using slflc::AxisController;
using slflc::sim::SecondOrderPlant;
using slflc::sim::SecondOrderRun;

const SecondOrderPlant disturbed{1.0, 5.0};  // Delta = x1^2, w = 5
const SecondOrderPlant undisturbed{0.0, 0.0};

slflc::SlflcParams paper_slflc() { return slflc::sim::section_iv_slflc_params(); }

SecondOrderRun fly(const slflc::AxisParams& params, const SecondOrderPlant& plant,
                   double duration = 5.0) {
    AxisController c;
    EXPECT_TRUE(c.configure(params).ok);
    return slflc::sim::simulate_second_order(c, plant, {5.0, 0.0}, duration, 0.01, 10);
}

double rms_difference(const std::vector<double>& a, const std::vector<double>& b) {
    double sum = 0;
    for (std::size_t i = 0; i < a.size(); ++i) sum += (a[i] - b[i]) * (a[i] - b[i]);
    return std::sqrt(sum / a.size());
}

TEST(SecondOrder, FlcSettlesAtDisturbanceOverK1) {
    const auto run = fly(slflc::FlcParams{25, 10}, disturbed, 10.0);
    // x1 = d / k1 with d = x1^2 + 5 -> 0.2 to first order (remark 2)
    EXPECT_NEAR(run.x1.back(), 0.2, 0.002);
    EXPECT_NEAR(run.x2.back(), 0.0, 1e-3);
}

TEST(SecondOrder, FlcIRemovesTheSteadyError) {
    slflc::FlcIParams p;
    p.k1 = 25;
    p.k2 = 10;
    p.k_int = 25;
    const auto run = fly(p, disturbed, 20.0);
    EXPECT_NEAR(run.x1.back(), 0.0, 2e-3);
}

TEST(SecondOrder, SlflcLearnsTheDisturbanceAndFollowsNominal) {
    const auto sl = fly(paper_slflc(), disturbed);
    const auto ncp = fly(slflc::FlcParams{25, 10}, undisturbed);
    const auto flc = fly(slflc::FlcParams{25, 10}, disturbed);
    EXPECT_NEAR(sl.disturbance_estimate.back(), 5.0, 0.05);
    EXPECT_TRUE(std::isfinite(sl.k1.back()));
    EXPECT_TRUE(std::isfinite(sl.k2.back()));
    EXPECT_LT(rms_difference(sl.x1, ncp.x1), rms_difference(flc.x1, ncp.x1));
}

}  // namespace
