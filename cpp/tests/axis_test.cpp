// Unit tests of the single-axis laws: equations, learning rules, dead zone, limits, rejection.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "slflc/sim/second_order.hpp"
#include "slflc/slflc.hpp"

namespace {

using namespace slflc;
constexpr double nan_v = std::numeric_limits<double>::quiet_NaN();
constexpr double inf_v = std::numeric_limits<double>::infinity();

SlflcParams section_iv() { return slflc::sim::section_iv_slflc_params(); }

TEST(Laws, EquationsAsWritten) {
    EXPECT_DOUBLE_EQ(flc_feedback(2, 3, 0.5, -1), 2 * 0.5 - 3);
    EXPECT_DOUBLE_EQ(flc_i_feedback(2, 3, 4, 0.5, -1, 0.25), 2 * 0.5 - 3 + 1);
    EXPECT_DOUBLE_EQ(slflc_feedback(2, 3, 0.5, -1, 0.7), 2 * 0.5 - 3 - 0.7);
    EXPECT_DOUBLE_EQ(closed_loop_error(1.5, 0.5, -1, 25, 10), 1.5 - 10 + 12.5);
    EXPECT_DOUBLE_EQ(gain_rate(0.75, 2, -3), -4.5);
    EXPECT_DOUBLE_EQ(disturbance_estimate_rate(3, 2), -6);
    // the gradient rule (14): k' = -alpha dC/dk with dC/dk = c * (-e) from eq. 11b
    const double c = 1.3, e = 0.4, alpha = 0.2;
    EXPECT_DOUBLE_EQ(gain_rate(alpha, c, e), -alpha * c * (-e));
}

TEST(Laws, GainRuleIsGradientDescentOnTheCost) {
    // eqs. 11b-17: with e2' = -k1 e1 - k2 e2 - d + d_hat, C = c^2 / 2 and k1' = -alpha dC/dk1
    const double e1 = 0.3, e2 = -0.2, d = 1.1, d_hat = 0.4, k2 = 3, alpha = 0.5;
    const auto cost = [&](double k1, double dh) {
        const double e2_dot = -k1 * e1 - k2 * e2 - d + dh;
        return closed_loop_cost(closed_loop_error(e2_dot, e1, e2, 25, 10));
    };
    const double k1 = 9, h = 1e-6;
    const double c = closed_loop_error(-k1 * e1 - k2 * e2 - d + d_hat, e1, e2, 25, 10);
    const double dC_dk1 = (cost(k1 + h, d_hat) - cost(k1 - h, d_hat)) / (2 * h);
    const double dC_ddhat = (cost(k1, d_hat + h) - cost(k1, d_hat - h)) / (2 * h);
    EXPECT_NEAR(gain_rate(alpha, c, e1), -alpha * dC_dk1, 1e-6);               // eq. 17
    EXPECT_NEAR(disturbance_estimate_rate(alpha, c), -alpha * dC_ddhat, 1e-6);  // eq. 19
}

// The law registry: one entry per law; a key finds its index and the index its law, by type.
TEST(LawRegistry, KeysFindTheirLawAndTheLawItsParameters) {
    EXPECT_EQ(slflc::Laws::size, std::variant_size_v<slflc::AxisParams>);
    for (std::size_t i = 0; i < slflc::Laws::size; ++i) {
        EXPECT_EQ(slflc::law_index(slflc::law_names[i].key), int(i));
        for (std::size_t j = 0; j < i; ++j)
            EXPECT_STRNE(slflc::law_names[i].key, slflc::law_names[j].key);
        // with_law hands over the law's type: its params_type is the variant's alternative i
        const std::size_t params_index = slflc::with_law(i, [](auto tag) {
            using Axis = typename decltype(tag)::axis;
            return slflc::AxisParams{typename Axis::params_type{}}.index();
        });
        EXPECT_EQ(params_index, i) << slflc::law_names[i].key;
    }
    EXPECT_EQ(slflc::law_index("sl_flc"), 2);
    EXPECT_EQ(slflc::law_index("sl_fl"), -1);
    EXPECT_EQ(slflc::law_index("sl_flc_"), -1);
    EXPECT_EQ(slflc::law_index(""), -1);
    EXPECT_STREQ(slflc::law_names[slflc::law_index("indi")].label, "INDI");
    EXPECT_TRUE(slflc::law_names[slflc::law_index("indi")].accelerometer);
    // an AxisController configured from a law's parameters flies that law
    slflc::AxisController c;
    slflc::SlflcParams p;
    p.k1_des = p.k1_initial = 2.0;
    p.k2_des = p.k2_initial = 3.0;
    ASSERT_TRUE(c.configure(p));
    EXPECT_EQ(c.k1(), 2.0);
}

TEST(FlcAxis, FeedbackPlusFeedforward) {
    FlcAxis axis;
    ASSERT_TRUE(axis.configure({4, 3, 0.0, {}}).ok);
    const AxisOutput out = axis.step({1.0, 0.5}, {1.5, 0.0, 2.0}, 0.01);
    EXPECT_EQ(out.status, StepStatus::ok);
    EXPECT_DOUBLE_EQ(out.command, 4 * 0.5 + 3 * -0.5 + 2.0);
}

TEST(FlcAxis, OffsetActsLikeAFixedDisturbanceEstimate) {
    FlcAxis axis;
    ASSERT_TRUE(axis.configure({4, 3, 0.3, {}}).ok);
    EXPECT_DOUBLE_EQ(axis.step({0, 0}, {}, 0.01).command, -0.3);
}

TEST(SlflcAxis, WithoutLearningItIsFlcWithOffset) {
    SlflcParams p = section_iv();
    p.alpha1 = p.alpha2 = p.alpha_d = 0.0;
    p.disturbance_estimate_initial = 0.4;
    p.allow_unstable = true;  // alpha_d = 0 gives b3 = 0
    SlflcAxis sl;
    ASSERT_TRUE(sl.configure(p).ok);
    FlcAxis flc;
    ASSERT_TRUE(flc.configure({9, 3, 0.4, {}}).ok);
    for (int i = 0; i < 50; ++i) {
        const AxisMeasurement m{std::sin(0.1 * i), std::cos(0.1 * i)};
        const AxisReference r{0.2, 0.1, 0.05};
        EXPECT_DOUBLE_EQ(sl.step(m, r, 0.01).command, flc.step(m, r, 0.01).command);
    }
}

TEST(SlflcAxis, OneLearningStepFollowsEquations17And19) {
    SlflcAxis axis;
    ASSERT_TRUE(axis.configure(section_iv()).ok);
    const double dt = 0.01;
    axis.step({1.0, 0.0}, {}, dt);  // first sample: no derivative yet, nothing learnt
    EXPECT_DOUBLE_EQ(axis.k1(), 9);
    EXPECT_DOUBLE_EQ(axis.disturbance_estimate(), 0);
    const AxisOutput out = axis.step({0.99, -0.5}, {}, dt);
    const double e1 = -0.99, e2 = 0.5, e2_dot = -(-0.5 - 0.0) / dt;
    const double c = e2_dot + 10 * e2 + 25 * e1;
    EXPECT_DOUBLE_EQ(out.e2_dot, e2_dot);
    EXPECT_NEAR(axis.k1(), 9 + dt * 0.75 * c * e1, 1e-12);
    EXPECT_NEAR(axis.k2(), 3 + dt * 0.75 * c * e2, 1e-12);
    EXPECT_NEAR(axis.disturbance_estimate(), -dt * 3 * c, 1e-12);
    EXPECT_NEAR(out.command, axis.k1() * e1 + axis.k2() * e2 - axis.disturbance_estimate(), 1e-12);
}

TEST(SlflcAxis, DeadZoneStopsGainsButNotTheEstimate) {
    SlflcParams p = section_iv();
    p.dead_zone_e1 = 0.2;
    p.dead_zone_e2 = 0.07;
    SlflcAxis axis;
    ASSERT_TRUE(axis.configure(p).ok);
    axis.step({0.1, 0.0}, {}, 0.01);
    axis.step({0.1, 0.05}, {}, 0.01);
    EXPECT_DOUBLE_EQ(axis.k1(), 9);
    EXPECT_DOUBLE_EQ(axis.k2(), 3);
    EXPECT_NE(axis.disturbance_estimate(), 0.0);
}

TEST(SlflcAxis, BoundsHoldGainsAndEstimate) {
    SlflcParams p = section_iv();
    p.k1_min = 8.5;
    p.k1_max = 9.5;
    p.k2_min = 2.5;
    p.k2_max = 3.5;
    p.disturbance_estimate_min = -1;
    p.disturbance_estimate_max = 1;
    SlflcAxis axis;
    ASSERT_TRUE(axis.configure(p).ok);
    for (int i = 0; i < 400; ++i) {
        axis.step({5.0 * std::sin(0.3 * i), 20.0 * std::cos(0.7 * i)}, {}, 0.01);
        ASSERT_GE(axis.k1(), 8.5);
        ASSERT_LE(axis.k1(), 9.5);
        ASSERT_GE(axis.k2(), 2.5);
        ASSERT_LE(axis.k2(), 3.5);
        ASSERT_GE(axis.disturbance_estimate(), -1);
        ASSERT_LE(axis.disturbance_estimate(), 1);
    }
}

TEST(SlflcAxis, UnstableParametersAreRefusedUnlessOverridden) {
    SlflcParams p = section_iv();
    p.k1_initial = 0.1;
    p.k2_initial = 0.1;
    p.k1_des = 100;
    p.k2_des = 0.1;
    p.alpha_d = 1;
    ASSERT_LT(stability_margin(0.1, 0.1, 100, 0.1, 1), 0);
    SlflcAxis axis;
    const ConfigCheck c = axis.configure(p);
    EXPECT_FALSE(c.ok);
    EXPECT_STREQ(c.field, "alpha_d");
    EXPECT_NE(std::strstr(c.message, "eq. 30"), nullptr);
    p.allow_unstable = true;
    EXPECT_TRUE(axis.configure(p).ok);
}

TEST(SlflcAxis, SectionIvParametersAreStable) {
    EXPECT_EQ(stability_verdict(9, 3, 25, 10, 3), StabilityVerdict::stable);
    EXPECT_DOUBLE_EQ(stability_margin(9, 3, 25, 10, 3), 10 * 9 + (9 + 30 - 25) * 3 + 27);
    const auto b = stability_coefficients(9, 3, 25, 10, 3);
    EXPECT_DOUBLE_EQ(b.b1 * b.b2 - b.b3, stability_margin(9, 3, 25, 10, 3));
}

TEST(Configuration, ErrorsNameTheField) {
    SlflcParams p = section_iv();
    p.alpha1 = -0.1;
    ConfigCheck c = check(p);
    EXPECT_FALSE(c.ok);
    EXPECT_STREQ(c.field, "alpha1");
    p = section_iv();
    p.k2_des = nan_v;
    EXPECT_STREQ(check(p).field, "k2_des");
    p = section_iv();
    p.limits.command_min = 2;
    p.limits.command_max = 1;
    EXPECT_STREQ(check(p).field, "command_max");
    FlcParams f{-1, 1, 0, {}};
    EXPECT_STREQ(check(f).field, "k1");
    FlcIParams fi;
    fi.k1 = 2;
    fi.k2 = 2;
    fi.k_int = 5;  // above k1 k2 = 4: unstable
    EXPECT_STREQ(check(fi).field, "k_int");
    DobFlcParams d;
    d.observer_gain = 0;
    EXPECT_STREQ(check(d).field, "observer_gain");
}

TEST(Configuration, FailedConfigureKeepsTheOldParameters) {
    SlflcAxis axis;
    ASSERT_TRUE(axis.configure(section_iv()).ok);
    SlflcParams bad = section_iv();
    bad.k1_des = -1;
    EXPECT_FALSE(axis.configure(bad).ok);
    EXPECT_DOUBLE_EQ(axis.params().k1_des, 25);
}

template <class Axis, class Params>
void expect_rejections_hold_command(const Params& params) {
    Axis axis;
    ASSERT_TRUE(axis.configure(params).ok);
    const AxisOutput good = axis.step({0.3, 0.1}, {}, 0.01);
    for (const AxisMeasurement& bad :
         {AxisMeasurement{nan_v, 0}, AxisMeasurement{0, inf_v}, AxisMeasurement{0, 0, -inf_v}}) {
        const AxisOutput out = axis.step(bad, {}, 0.01);
        EXPECT_EQ(out.status, StepStatus::rejected_measurement);
        EXPECT_DOUBLE_EQ(out.command, good.command);
    }
    EXPECT_EQ(axis.step({0, 0}, {nan_v, 0, 0}, 0.01).status, StepStatus::rejected_reference);
    for (double dt : {0.0, -0.01, nan_v, inf_v})
        EXPECT_EQ(axis.step({0, 0}, {}, dt).status, StepStatus::rejected_dt);
    EXPECT_EQ(axis.counters().rejected, 8u);
    EXPECT_EQ(axis.counters().steps, 9u);
    EXPECT_TRUE(std::isfinite(axis.step({0.2, 0.1}, {}, 0.01).command));
}

TEST(Rejection, EveryLawRejectsBadInputsAndHolds) {
    expect_rejections_hold_command<FlcAxis>(FlcParams{25, 10, 0, {}});
    FlcIParams fi;
    fi.k1 = 25;
    fi.k2 = 10;
    fi.k_int = 25;
    expect_rejections_hold_command<FlcIAxis>(fi);
    expect_rejections_hold_command<SlflcAxis>(section_iv());
    DobFlcParams d;
    d.k1 = 25;
    d.k2 = 10;
    d.observer_gain = 5;
    expect_rejections_hold_command<DobFlcAxis>(d);
}

TEST(Rejection, StateIsUntouchedByARejectedStep) {
    SlflcAxis a, b;
    ASSERT_TRUE(a.configure(section_iv()).ok);
    ASSERT_TRUE(b.configure(section_iv()).ok);
    for (int i = 0; i < 20; ++i) {
        const AxisMeasurement m{std::sin(0.2 * i), std::cos(0.2 * i)};
        a.step(m, {}, 0.01);
        a.step({nan_v, 0}, {}, 0.01);
        b.step(m, {}, 0.01);
    }
    EXPECT_DOUBLE_EQ(a.k1(), b.k1());
    EXPECT_DOUBLE_EQ(a.disturbance_estimate(), b.disturbance_estimate());
}

TEST(Limits, CommandStaysInsideAndEstimateDoesNotWindUp) {
    SlflcParams p = section_iv();
    p.limits.command_min = -2;
    p.limits.command_max = 2;
    SlflcAxis axis;
    ASSERT_TRUE(axis.configure(p).ok);
    for (int i = 0; i < 1000; ++i) {
        // a disturbance the saturated command can never overcome: error keeps growing
        const AxisOutput out = axis.step({-0.01 * i, -1.0}, {}, 0.01);
        ASSERT_GE(out.command, -2);
        ASSERT_LE(out.command, 2);
    }
    EXPECT_GT(axis.counters().saturated, 900u);
    // the command is pinned at +2 by e > 0; d_hat must not have been driven ever more negative
    // (d_hat enters with a minus sign) while the command was saturated
    EXPECT_GT(axis.disturbance_estimate(), -5.0);
}

TEST(FlcIAxis, IntegralFreezesWhileSaturated) {
    FlcIParams p;
    p.k1 = 25;
    p.k2 = 10;
    p.k_int = 25;
    p.limits.command_max = 1;
    FlcIAxis axis;
    ASSERT_TRUE(axis.configure(p).ok);
    for (int i = 0; i < 100; ++i) axis.step({-1.0, 0.0}, {}, 0.01);  // e1 = 1, command pinned
    EXPECT_DOUBLE_EQ(axis.integral(), 0.0);
    p.limits.command_max = unset;
    p.integral_limit = 0.3;
    ASSERT_TRUE(axis.configure(p).ok);
    for (int i = 0; i < 100; ++i) axis.step({-1.0, 0.0}, {}, 0.01);
    EXPECT_DOUBLE_EQ(axis.integral(), 0.3);
}

TEST(DobFlcAxis, ObserverConvergesToAConstantDisturbance) {
    // Plant x2' = v + d with d = 2, integrated exactly between samples.
    DobFlcParams p;
    p.k1 = 25;
    p.k2 = 10;
    p.observer_gain = 20;
    DobFlcAxis axis;
    ASSERT_TRUE(axis.configure(p).ok);
    double x1 = 1, x2 = 0;
    const double dt = 0.001;
    for (int i = 0; i < 5000; ++i) {
        const double v = axis.step({x1, x2}, {}, dt).command;
        x1 += x2 * dt + 0.5 * (v + 2) * dt * dt;
        x2 += (v + 2) * dt;
    }
    EXPECT_NEAR(axis.disturbance_estimate(), 2.0, 0.02);
    EXPECT_NEAR(x1, 0.0, 1e-3);
}

TEST(AccelerationEstimator, FilteredDifferenceOfVelocity) {
    AccelerationEstimator raw, filtered;
    filtered.set_time_constant(0.05);
    for (int i = 0; i < 200; ++i) {
        const double v = 3.0 * i * 0.01;  // constant acceleration 3
        raw.update(v, nan_v, 0.01);
        filtered.update(v, nan_v, 0.01);
    }
    EXPECT_NEAR(raw.value(), 3.0, 1e-9);
    EXPECT_NEAR(filtered.value(), 3.0, 1e-6);
    AccelerationEstimator measured;
    measured.update(0.0, 7.0, 0.01);
    EXPECT_TRUE(measured.valid());
    EXPECT_DOUBLE_EQ(measured.value(), 7.0);
}

TEST(AxisController, RunsEachLawThroughOneInterface) {
    AxisController c;
    ASSERT_TRUE(c.configure(section_iv()).ok);
    EXPECT_DOUBLE_EQ(c.k1(), 9);
    ASSERT_TRUE(c.configure(FlcParams{25, 10, 0.5, {}}).ok);
    EXPECT_DOUBLE_EQ(c.disturbance_estimate(), 0.5);
    EXPECT_FALSE(c.configure(FlcParams{-25, 10, 0.5, {}}).ok);
    EXPECT_DOUBLE_EQ(c.k1(), 25);  // unchanged
}

TEST(AxisController, RefusesToStepBeforeItIsConfigured) {
    AxisController axis;
    EXPECT_FALSE(axis.configured());
    const AxisOutput out = axis.step({1.0, 0.0}, {}, 0.01);
    EXPECT_EQ(out.status, StepStatus::not_configured);
    EXPECT_EQ(out.command, 0.0);
    FlcParams p;
    p.k1 = 4.0;
    p.k2 = 3.0;
    ASSERT_TRUE(axis.configure(p));
    EXPECT_TRUE(axis.configured());
    EXPECT_EQ(axis.step({1.0, 0.0}, {}, 0.01).status, StepStatus::ok);
}

TEST(DobFlcAxis, ObserverStepIsTheExactSolutionOfItsStateEquation) {
    // z' = -L z + f with f held: z(dt) = e^{-L dt} z0 + (1 - e^{-L dt}) f / L; check against a
    // fine RK4 integration of observer_state_rate (eq. of Remark 4) over the same step.
    const double L = 2.5, z0 = 0.7, x2 = -0.3, v = 1.1, dt = 0.05;
    double z = z0;
    const int n = 1000;
    const double h = dt / n;
    for (int i = 0; i < n; ++i) {
        const double k1 = observer_state_rate(L, z, x2, v);
        const double k2 = observer_state_rate(L, z + h / 2 * k1, x2, v);
        const double k3 = observer_state_rate(L, z + h / 2 * k2, x2, v);
        const double k4 = observer_state_rate(L, z + h * k3, x2, v);
        z += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    EXPECT_NEAR(observer_state_step(L, z0, x2, v, dt), z, 1e-12);
}

TEST(FilteredDifference, LowPassesTheBackwardDifferenceAsItsEquationSays) {
    // x = 3 t: the raw difference is 3 from the second sample on; seeded at 0 the filter
    // approaches it as 1 - (1 - b)^k, unseeded it starts at the raw value.
    const double dt = 0.01, tau = 0.05, b = low_pass_blend(dt, tau);
    EXPECT_DOUBLE_EQ(b, 1.0 - std::exp(-dt / tau));
    EXPECT_EQ(low_pass_blend(dt, 0.0), 1.0);
    FilteredDifference<double> seeded, unseeded;
    seeded.seed(0.0);
    EXPECT_FALSE(seeded.update(0.0, dt, b));
    EXPECT_FALSE(unseeded.update(0.0, dt, b));
    EXPECT_FALSE(unseeded.valid());
    for (int k = 1; k <= 20; ++k) {
        ASSERT_TRUE(seeded.update(3.0 * k * dt, dt, b));
        unseeded.update(3.0 * k * dt, dt, b);
        EXPECT_NEAR(seeded.value(), 3.0 * (1.0 - std::pow(1.0 - b, k)), 1e-9);
        EXPECT_NEAR(unseeded.value(), 3.0, 1e-9);
    }
    FilteredDifference<double> raw;
    raw.seed(100.0);
    raw.update(1.0, dt, 1.0);
    raw.update(1.5, dt, 1.0);  // tau = 0: the raw difference, whatever the seed
    EXPECT_NEAR(raw.value(), 50.0, 1e-9);
}

}  // namespace
