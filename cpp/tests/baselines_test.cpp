// The baselines (not in the paper): SL-FLC's equivalent PID, L1 adaptive augmentation and INDI. What
// theory predicts for each: the PID coincides with SL-FLC when SL-FLC's gains are frozen; L1's
// piecewise-constant law leaves a steady error of exactly (1 - e^{-p Ts}) of FLC's; the PID and
// INDI leave none; every law rejects bad input, keeps its limits and does not wind up.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "slflc/sim/sensors.hpp"
#include "slflc/slflc.hpp"

namespace {

using namespace slflc;
constexpr double nan_v = std::numeric_limits<double>::quiet_NaN();
constexpr double inf_v = std::numeric_limits<double>::infinity();

// SL-FLC's parameters whose equivalent PID is (s + 2)^3: b1 = k2 + alpha_d = 6,
// b2 = k1 + k2_des alpha_d = 12, b3 = k1_des alpha_d = 8.
SlflcParams triple_pole() {
    SlflcParams p;
    p.k1_des = 8, p.k2_des = 4, p.k1_initial = 8, p.k2_initial = 5, p.alpha_d = 1;
    return p;
}

L1Params l1_params() {
    L1Params p;
    p.k1 = 4, p.k2 = 4;  // (s + 2)^2
    p.filter_bandwidth = 20, p.predictor_pole = 5;
    return p;
}

IndiParams indi_params() {
    IndiParams p;
    p.k1 = 4, p.k2 = 4;
    p.filter_bandwidth = 20;
    return p;
}

// The plant x2' = gain v + d on one axis, v held over each sample and integrated exactly; the
// measured acceleration (when `accelerometer`) is the mean over the sample just ended, which is
// what an ideal accelerometer averaged over the sample reads.
struct DoubleIntegrator {
    double x1 = 0.0, x2 = 0.0, a = nan_v;
    void advance(double v, double gain, double d, double dt) {
        const double acc = gain * v + d;
        x1 += x2 * dt + 0.5 * acc * dt * dt;
        x2 += acc * dt;
        a = acc;
    }
};

// Flies `axis` to the origin from x1 = 0 for `duration` under d (from t = 0) and, from
// t_step on, the input gain `gain_after` with the matching gravity disturbance
// (gain - 1) g of a mass step on the vertical axis (x2' = (m_model/m) (v + g) - g).
template <class Axis>
DoubleIntegrator fly(Axis& axis, double d, double duration, double t_step = 1e9,
                     double gain_after = 1.0, bool accelerometer = false, double dt = 0.001) {
    DoubleIntegrator plant;
    const long n = std::lround(duration / dt);
    for (long i = 0; i < n; ++i) {
        const bool stepped = i * dt >= t_step;
        const double gain = stepped ? gain_after : 1.0;
        const double dist = d + (stepped ? (gain_after - 1.0) * standard_gravity : 0.0);
        const double v =
            axis.step({plant.x1, plant.x2, accelerometer ? plant.a : nan_v}, {}, dt).command;
        plant.advance(v, gain, dist, dt);
    }
    return plant;
}

TEST(PidEquivalent, GainsAreEquation29AtTheInitialGains) {
    const PidEquivalentParams p = pid_equivalent_of(triple_pole());
    const StabilityCoefficients b = pid_gains(p);
    const StabilityCoefficients expected = stability_coefficients(8, 5, 8, 4, 1);
    EXPECT_EQ(b.b1, expected.b1);  // kd
    EXPECT_EQ(b.b2, expected.b2);  // kp
    EXPECT_EQ(b.b3, expected.b3);  // ki
    EXPECT_DOUBLE_EQ(b.b1, 6);
    EXPECT_DOUBLE_EQ(b.b2, 12);
    EXPECT_DOUBLE_EQ(b.b3, 8);
}

TEST(PidEquivalent, CoincidesWithSlflcWhoseGainsAreFrozen) {
    // A disturbed, noisy flight with saturation and the filtered acceleration estimate: every
    // command equal to rounding, d_hat(0) included.
    SlflcParams s = triple_pole();
    s.disturbance_estimate_initial = 0.4;
    s.limits.command_min = -3, s.limits.command_max = 3;
    s.limits.acceleration_filter_tau = 0.05;
    SlflcAxis sl;
    PidEquivalentAxis pid;
    ASSERT_TRUE(sl.configure(s));
    ASSERT_TRUE(pid.configure(pid_equivalent_of(s)));
    DoubleIntegrator plant;
    plant.x1 = 0.5;
    double worst = 0.0;
    long saturated = 0;
    for (int i = 0; i < 6000; ++i) {
        const double t = 0.01 * i;
        // a step of 1 m at t = 20 s saturates the command for a while
        const AxisReference r{std::sin(0.5 * t) + (t >= 20 ? 1.0 : 0.0), 0.5 * std::cos(0.5 * t),
                              -0.25 * std::sin(0.5 * t)};
        const AxisMeasurement m{plant.x1 + 1e-4 * std::sin(37.0 * i), plant.x2};
        const AxisOutput a = sl.step(m, r, 0.01), b = pid.step(m, r, 0.01);
        worst = std::fmax(worst, std::fabs(a.command - b.command));
        saturated += a.saturated;
        plant.advance(a.command, 1.0, 2.0 + (t > 30 ? -3.0 : 0.0), 0.01);
    }
    EXPECT_LT(worst, 1e-12);
    EXPECT_GT(saturated, 0);  // the anti-windup was exercised too
    EXPECT_NEAR(sl.disturbance_estimate(), pid.disturbance_estimate(), 1e-12);
}

TEST(PidEquivalent, RefusesWhatSlflcRefuses) {
    PidEquivalentParams p = pid_equivalent_of(triple_pole());
    p.alpha_d = 0.0;
    EXPECT_TRUE(check(p));  // a PD with offset
    p.k1_des = 1000, p.alpha_d = 1;  // b3 = 1000 > b1 b2 = 6 * 12
    const ConfigCheck c = check(p);
    EXPECT_FALSE(c);
    EXPECT_STREQ(c.field, "alpha_d");
    p = pid_equivalent_of(triple_pole());
    p.disturbance_estimate_min = 1.0;  // above d_hat(0) = 0
    EXPECT_STREQ(check(p).field, "disturbance_estimate_min");
}

TEST(PidEquivalent, RejectsAConstantForceAndAMassStep) {
    // Loop (s + 2)^3: the error of a step decays as t^2 e^{-2t}; after 20 s and 15 s of it the
    // steady error is zero (integral action) to far below 1e-6 of FLC's offset d / k1.
    const SlflcParams s = triple_pole();
    const double d = 2.0, flc_offset = d / s.k1_initial;
    PidEquivalentAxis pid;
    ASSERT_TRUE(pid.configure(pid_equivalent_of(s)));
    EXPECT_LT(std::fabs(fly(pid, d, 20.0).x1), 1e-6 * flc_offset);
    // mass 1 -> 1.25 (gain 0.8): s^3 + 0.8 (b1 s^2 + b2 s + b3), Hurwitz as 0.8 b1 b2 > b3
    pid.reset();
    const double gain = 0.8, d_mass = (gain - 1.0) * standard_gravity;
    EXPECT_LT(std::fabs(fly(pid, 0.0, 25.0, 5.0, gain).x1), 1e-6 * std::fabs(d_mass) / s.k1_initial);
}

TEST(L1, SteadyErrorIsThePiecewiseConstantLawsResidual) {
    // At the fixed point of the sampled loop (laws.hpp): sigma_hat = e^{-p Ts} d, so the error is
    // FLC's offset -d / k1 times (1 - e^{-p Ts}), with Ts = dt here.
    const L1Params p = l1_params();
    const double d = 2.0, dt = 0.001;
    const double residual = -std::expm1(-p.predictor_pole * dt) * d / p.k1;
    L1Axis axis;
    ASSERT_TRUE(axis.configure(p));
    const DoubleIntegrator end = fly(axis, d, 15.0);
    EXPECT_NEAR(end.x1, residual, 1e-9);  // e1 = -x1 = -residual
    EXPECT_NEAR(axis.sigma_hat(), std::exp(-p.predictor_pole * dt) * d, 1e-9);
    // a set Ts = 10 dt: the residual grows with p Ts
    L1Params slow = p;
    slow.adaptation_sample_time = 10 * dt;
    ASSERT_TRUE(axis.configure(slow));
    const double x1 = fly(axis, d, 15.0).x1;
    EXPECT_LT(std::fabs(x1), -std::expm1(-p.predictor_pole * 10 * dt) * d / p.k1 * 1.05);
    EXPECT_GT(std::fabs(x1), 5 * residual);
}

TEST(L1, RejectsAMassStep) {
    // the mass step: x2' = 0.8 v - 0.2 g; at rest v = 0.2 g / 0.8, so the predictor (x2' = v + d)
    // sees d = -v, and the same residual fraction of it is left
    const L1Params p = l1_params();
    const double dt = 0.001, gain = 0.8;
    const double d_seen = -(gain - 1.0) * standard_gravity / gain;
    L1Axis axis;
    ASSERT_TRUE(axis.configure(p));
    const double x1 = fly(axis, 0.0, 20.0, 5.0, gain).x1;
    EXPECT_NEAR(x1, std::expm1(-p.predictor_pole * dt) * d_seen / p.k1, 1e-8);
}

TEST(L1, FilterNormMatchesTheImpulseResponseInClosedForm) {
    // k1 = 2, k2 = 3 (poles -1, -2), omega = 4: by partial fractions
    // g1 = -e^{-t}/3 + e^{-2t} - 2 e^{-4t}/3,  g2 = e^{-t}/3 - 2 e^{-2t} + 8 e^{-4t}/3.
    double n1 = 0, n2 = 0;
    const double h = 1e-4;  // midpoints: error ~ h^2, far below the tolerance
    for (double t = 0.5 * h; t < 40.0; t += h) {
        n1 += h * std::fabs(-std::exp(-t) / 3 + std::exp(-2 * t) - 2 * std::exp(-4 * t) / 3);
        n2 += h * std::fabs(std::exp(-t) / 3 - 2 * std::exp(-2 * t) + 8 * std::exp(-4 * t) / 3);
    }
    EXPECT_NEAR(l1_filter_norm(2, 3, 4), std::fmax(n1, n2), 1e-5 * std::fmax(n1, n2));
    // a faster filter leaves less of G: the norm falls
    EXPECT_LT(l1_filter_norm(2, 3, 40), l1_filter_norm(2, 3, 4));
}

TEST(L1, TheFiltersConditionIsChecked) {
    L1Params p = l1_params();
    const double norm = l1_filter_norm(p.k1, p.k2, p.filter_bandwidth);
    ASSERT_TRUE(std::isfinite(norm));
    p.lipschitz = 0.9 / norm;
    EXPECT_TRUE(check(p));
    p.lipschitz = 1.1 / norm;
    const ConfigCheck c = check(p);
    EXPECT_FALSE(c);
    EXPECT_STREQ(c.field, "filter_bandwidth");
    p.lipschitz = 0.0;  // time-varying uncertainty only: any bandwidth
    p.filter_bandwidth = 1e-3;
    EXPECT_TRUE(check(p));
}

TEST(Indi, RejectsAConstantForceAndAMassStepWithoutSteadyError) {
    // with an ideal accelerometer, a_f - v_f -> d: zero steady error, whatever d or the gain
    const IndiParams p = indi_params();
    IndiAxis axis;
    ASSERT_TRUE(axis.configure(p));
    const double d = 2.0;
    EXPECT_LT(std::fabs(fly(axis, d, 20.0, 1e9, 1.0, true).x1), 1e-6 * d / p.k1);
    EXPECT_NEAR(axis.disturbance_estimate(), d, 1e-6);
    axis.reset();
    const double gain = 0.8;
    EXPECT_LT(std::fabs(fly(axis, 0.0, 25.0, 5.0, gain, true).x1),
              1e-6 * std::fabs((gain - 1.0) * standard_gravity) / p.k1);
    // and with the axis' own velocity-difference estimate instead of an accelerometer
    axis.reset();
    EXPECT_LT(std::fabs(fly(axis, d, 20.0).x1), 1e-6 * d / p.k1);
}

TEST(Indi, IncrementIsTheAccelerationErrorOnTheFilteredCommand) {
    IndiAxis axis;
    ASSERT_TRUE(axis.configure(indi_params()));
    // first step with a measured acceleration: the filters start there
    const AxisOutput first = axis.step({0.1, 0.0, 0.3}, {}, 0.01);
    EXPECT_DOUBLE_EQ(first.command, 0.0 + (4 * -0.1 - 0.3));  // v_f = held 0, a_f = 0.3
    const AxisOutput second = axis.step({0.1, 0.0, 0.5}, {}, 0.01);
    const double blend = 1 - std::exp(-20 * 0.01);
    const double a_f = 0.3 + blend * (0.5 - 0.3), v_f = blend * first.command;
    EXPECT_NEAR(second.command, v_f + (4 * -0.1 - a_f), 1e-15);
}

template <class Axis, class Params>
void expect_limits_hold_without_windup(const Params& params) {
    Params p = params;
    p.limits.command_min = -2;
    p.limits.command_max = 2;
    Axis axis;
    ASSERT_TRUE(axis.configure(p));
    DoubleIntegrator plant;
    // a disturbance of -5 that the limited command (|v| <= 2) can never overcome, for 5 s; then
    // it goes and the axis must recover at once (no wound-up state holds the command at +2)
    long pinned = 0;
    for (int i = 0; i < 1000; ++i) {
        const AxisOutput out = axis.step({plant.x1, plant.x2, plant.a}, {}, 0.005);
        ASSERT_GE(out.command, -2);
        ASSERT_LE(out.command, 2);
        pinned += out.saturated;
        plant.advance(out.command, 1.0, -5.0, 0.005);
    }
    EXPECT_GT(pinned, 900);
    plant = DoubleIntegrator{};  // back at the origin, at rest, without the disturbance
    plant.a = 0.0;
    double worst = 0.0;
    for (int i = 0; i < 400; ++i) {  // 2 s
        const AxisOutput out = axis.step({plant.x1, plant.x2, plant.a}, {}, 0.005);
        if (i > 200) worst = std::fmax(worst, out.command);
        plant.advance(out.command, 1.0, 0.0, 0.005);
    }
    EXPECT_LT(worst, 2.0);  // off the limit within a second
}

TEST(Limits, NewLawsKeepTheirLimitsAndDoNotWindUp) {
    expect_limits_hold_without_windup<PidEquivalentAxis>(pid_equivalent_of(triple_pole()));
    expect_limits_hold_without_windup<L1Axis>(l1_params());
    expect_limits_hold_without_windup<IndiAxis>(indi_params());
}

template <class Axis, class Params>
void expect_rejected_steps_hold(const Params& params) {
    Axis a, b;
    ASSERT_TRUE(a.configure(params));
    ASSERT_TRUE(b.configure(params));
    for (int i = 0; i < 50; ++i) {
        const AxisMeasurement m{std::sin(0.2 * i), std::cos(0.2 * i), 0.1 * i};
        const AxisOutput good = a.step(m, {}, 0.01);
        b.step(m, {}, 0.01);
        for (const AxisMeasurement& bad : {AxisMeasurement{nan_v, 0}, AxisMeasurement{0, inf_v},
                                          AxisMeasurement{0, 0, -inf_v}}) {
            const AxisOutput out = a.step(bad, {}, 0.01);
            EXPECT_EQ(out.status, StepStatus::rejected_measurement);
            EXPECT_EQ(out.command, good.command);
        }
        EXPECT_EQ(a.step(m, {nan_v, 0, 0}, 0.01).status, StepStatus::rejected_reference);
        EXPECT_EQ(a.step(m, {}, 0.0).status, StepStatus::rejected_dt);
    }
    // the rejected steps changed nothing: both axes step alike
    const AxisMeasurement m{0.3, -0.2, 0.5};
    EXPECT_EQ(a.step(m, {}, 0.01).command, b.step(m, {}, 0.01).command);
    EXPECT_EQ(a.disturbance_estimate(), b.disturbance_estimate());
    EXPECT_EQ(a.counters().rejected, 250u);
}

TEST(Rejection, NewLawsRejectBadInputsAndKeepTheirState) {
    expect_rejected_steps_hold<PidEquivalentAxis>(pid_equivalent_of(triple_pole()));
    expect_rejected_steps_hold<L1Axis>(l1_params());
    expect_rejected_steps_hold<IndiAxis>(indi_params());
}

TEST(Accelerometer, ReadsTheAccelerationPlusTheRotatedBias) {
    slflc::sim::MotionCaptureParams p;
    p.accelerometer_noise = 0.0;
    p.accelerometer_bias = {0.1, 0.0, 0.0};
    slflc::sim::MotionCapture mocap(p, 7);
    const auto yawed = slflc::quaternion_from_euler(0.0, 0.0, 0.5 * M_PI);  // body x -> world y
    const slflc::sim::Vec3 a = mocap.accelerometer({1.0, 2.0, 3.0}, yawed);
    EXPECT_NEAR(a.x, 1.0, 1e-15);
    EXPECT_NEAR(a.y, 2.1, 1e-15);
    EXPECT_NEAR(a.z, 3.0, 1e-15);
}

}  // namespace
