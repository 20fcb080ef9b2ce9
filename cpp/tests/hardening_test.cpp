// The hardening of the core against the outside fuzzing pass: dt range, input magnitudes,
// overflow rollback, configure() ranges, the total tilt limit and the thrust limits (in the
// manner of PX4's PositionControlTest).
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
constexpr double deg = M_PI / 180.0;

SlflcAxis section_iv_axis() {
    SlflcAxis axis;
    EXPECT_TRUE(axis.configure(slflc::sim::section_iv_slflc_params()).ok);
    return axis;
}

TEST(Clamp, NeverReturnsNaN) {
    EXPECT_EQ(clamp_to(nan_v, -20, 20), 0.0);
    EXPECT_EQ(clamp_to(nan_v, 5, 20), 5.0);
    EXPECT_EQ(clamp_to(nan_v, unset, -3), -3.0);
    EXPECT_EQ(clamp_to(nan_v, unset, unset), 0.0);
    EXPECT_EQ(clamp_to(inf_v, -20, 20), 20.0);
    EXPECT_EQ(clamp_to(-inf_v, -20, 20), -20.0);
}

TEST(DtRange, EndsAcceptedOutsideRejected) {
    for (double dt : {dt_min, 0.01, dt_max}) {
        SlflcAxis axis = section_iv_axis();
        EXPECT_EQ(axis.step({0.1, 0}, {}, dt).status, StepStatus::ok) << dt;
    }
    for (double dt : {0.0, 1e-310, 1e-300, 0.99 * dt_min, 1.01 * dt_max, 1e307, 1e308, inf_v,
                      nan_v, -0.01}) {
        SlflcAxis axis = section_iv_axis();
        EXPECT_EQ(axis.step({0.1, 0}, {}, dt).status, StepStatus::rejected_dt) << dt;
    }
}

// The fuzzer's case: after a normal step, one denormal (or huge) dt used to leave k1 = -inf,
// k2 = inf, d_hat = inf and every later command NaN.
TEST(DtRange, DenormalOrHugeDtLeavesTheStateUntouched) {
    for (double dt : {1e-310, 1e307}) {
        SlflcAxis axis = section_iv_axis();
        const AxisOutput first = axis.step({1.0, 0.0}, {}, 0.01);
        const double k1 = axis.k1(), k2 = axis.k2(), d = axis.disturbance_estimate();
        const AxisOutput out = axis.step({0.99, -0.5}, {}, dt);
        EXPECT_EQ(out.status, StepStatus::rejected_dt);
        EXPECT_EQ(out.command, first.command);
        EXPECT_EQ(axis.k1(), k1);
        EXPECT_EQ(axis.k2(), k2);
        EXPECT_EQ(axis.disturbance_estimate(), d);
        EXPECT_EQ(axis.counters().rejected, 1u);
        const AxisOutput next = axis.step({0.99, -0.5}, {}, 0.01);
        EXPECT_EQ(next.status, StepStatus::ok);
        EXPECT_TRUE(std::isfinite(next.command) && std::isfinite(axis.k1()));
    }
    FlcIAxis flc_i;
    ASSERT_TRUE(flc_i.configure(FlcIParams{}).ok);
    EXPECT_EQ(flc_i.step({1, 0}, {}, 1e308).status, StepStatus::rejected_dt);
    EXPECT_EQ(flc_i.integral(), 0.0);
}

TEST(Magnitude, MeasurementAndReferenceBeyondInputMaxAreRejected) {
    FlcParams p;
    p.k1 = 25, p.k2 = 10, p.limits.command_min = -20, p.limits.command_max = 20;
    FlcAxis axis;
    ASSERT_TRUE(axis.configure(p).ok);
    EXPECT_EQ(axis.step({input_max, -input_max}, {-input_max, input_max, 0}, 0.01).status,
              StepStatus::ok);
    EXPECT_EQ(axis.step({1.01 * input_max, 0}, {}, 0.01).status,
              StepStatus::rejected_measurement);
    EXPECT_EQ(axis.step({0, 0, -2 * input_max}, {}, 0.01).status,
              StepStatus::rejected_measurement);
    // the fuzzer's case: measurements and references of +-1e307 gave command = nan
    for (double big : {1e307, -1e307, 1e154}) {
        const AxisOutput m = axis.step({big, big}, {}, 0.01);
        EXPECT_EQ(m.status, StepStatus::rejected_measurement);
        EXPECT_TRUE(m.command >= -20 && m.command <= 20);
        const AxisOutput r = axis.step({0, 0}, {big, -big, big}, 0.01);
        EXPECT_EQ(r.status, StepStatus::rejected_reference);
        EXPECT_TRUE(r.command >= -20 && r.command <= 20);
    }
}

TEST(Overflow, AStepThatWouldOverflowIsRolledBack) {
    SlflcParams p;  // the largest gains and learning rates configure() accepts
    p.k1_des = p.k2_des = p.k1_initial = p.k2_initial = gain_max;
    p.alpha1 = p.alpha2 = p.alpha_d = learning_rate_max;
    p.allow_unstable = true;
    p.limits.command_min = -50, p.limits.command_max = 50;
    SlflcAxis axis;
    ASSERT_TRUE(axis.configure(p).ok);
    const AxisOutput first = axis.step({0, 0}, {}, 0.01);
    ASSERT_EQ(first.status, StepStatus::ok);
    // c ~ k_des e ~ 1e10 and k' = alpha c e ~ 1e19 per second: beyond state_max
    const AxisOutput out = axis.step({-input_max, input_max}, {}, dt_max);
    EXPECT_EQ(out.status, StepStatus::rejected_overflow);
    EXPECT_EQ(out.command, first.command);
    EXPECT_EQ(axis.k1(), gain_max);
    EXPECT_EQ(axis.k2(), gain_max);
    EXPECT_EQ(axis.disturbance_estimate(), 0.0);
    EXPECT_EQ(axis.counters().steps, 2u);
    EXPECT_EQ(axis.counters().rejected, 1u);
    EXPECT_EQ(axis.counters().saturated, 0u);
    // the estimator was restored too: the next ordinary step learns from the first sample
    const AxisOutput next = axis.step({0, 0}, {}, 0.01);
    EXPECT_EQ(next.status, StepStatus::ok);
    EXPECT_EQ(next.e2_dot, 0.0);
}

TEST(Overflow, FlcIIntegralStaysInsideStateMax) {
    FlcIParams p;
    p.k1 = p.k2 = 1;
    p.k_int = 0.5;
    FlcIAxis axis;
    ASSERT_TRUE(axis.configure(p).ok);
    const long steps = static_cast<long>(state_max / input_max) + 10;
    std::uint64_t overflow = 0;
    for (long i = 0; i < steps; ++i)
        overflow += axis.step({-input_max, 0}, {}, dt_max).status == StepStatus::rejected_overflow;
    EXPECT_GT(overflow, 0u);
    EXPECT_LE(std::fabs(axis.integral()), state_max);
    EXPECT_EQ(axis.counters().rejected, overflow);
}

TEST(HeldCommand, InsideTheLimitsBeforeTheFirstValidStep) {
    FlcParams p;
    p.limits.command_min = 5, p.limits.command_max = 10;
    FlcAxis axis;
    ASSERT_TRUE(axis.configure(p).ok);
    EXPECT_EQ(axis.step({nan_v, 0}, {}, 0.01).command, 5.0);
}

// Each law rejects finite extremes that would give non-finite output on ordinary inputs.
template <class Params>
void expect_rejected(Params p, const char* field) {
    const ConfigCheck c = check(p);
    EXPECT_FALSE(c.ok) << field;
    EXPECT_STREQ(c.field, field);
}

TEST(ConfigureRanges, EveryParameterIsBounded) {
    {
        FlcParams p;
        p.k1 = p.k2 = 1e308;
        expect_rejected(p, "k1");
        p = FlcParams{}, p.k2 = 2 * gain_max, expect_rejected(p, "k2");
        p = FlcParams{}, p.disturbance_offset = 1e7, expect_rejected(p, "disturbance_offset");
        p = FlcParams{}, p.limits.command_max = 1e7, expect_rejected(p, "command_max");
        p = FlcParams{}, p.limits.command_min = -1e300, expect_rejected(p, "command_min");
        p = FlcParams{}, p.limits.acceleration_filter_tau = 1e3,
        expect_rejected(p, "acceleration_filter_tau");
        p = FlcParams{}, p.k1 = gain_max, p.k2 = gain_max, p.limits.command_max = value_max;
        EXPECT_TRUE(check(p).ok);
    }
    {
        FlcIParams p;
        p.k1 = p.k2 = gain_max, p.k_int = 2 * gain_max, expect_rejected(p, "k_int");
        p = FlcIParams{}, p.integral_limit = 1e7, expect_rejected(p, "integral_limit");
    }
    {
        SlflcParams p = slflc::sim::section_iv_slflc_params();
        p.allow_unstable = true;
        SlflcParams q = p;
        q.k1_des = 1e5, expect_rejected(q, "k1_des");
        q = p, q.k2_initial = 1e5, expect_rejected(q, "k2_initial");
        q = p, q.alpha1 = 2 * learning_rate_max, expect_rejected(q, "alpha1");
        q = p, q.alpha_d = 1e155, expect_rejected(q, "alpha_d");
        q = p, q.dead_zone_e2 = 1e7, expect_rejected(q, "dead_zone_e2");
        q = p, q.k1_max = 1e300, expect_rejected(q, "k1_max");
        q = p, q.disturbance_estimate_min = -1e7, expect_rejected(q, "disturbance_estimate_min");
        q = p, q.disturbance_estimate_initial = 1e7,
        expect_rejected(q, "disturbance_estimate_initial");
    }
    {
        DobFlcParams p;
        p.observer_gain = 1e155, expect_rejected(p, "observer_gain");
        p = DobFlcParams{}, p.observer_gain = observer_gain_max;
        EXPECT_TRUE(check(p).ok);
    }
    {
        PositionControllerParams p;
        p.thrust_max = -1, expect_rejected(p, "thrust_max");
        p = {}, p.thrust_max = 0, expect_rejected(p, "thrust_max");
        p = {}, p.thrust_min = 5, p.thrust_max = 5, expect_rejected(p, "thrust_max");
        p = {}, p.thrust_max = 2 * thrust_limit_max, expect_rejected(p, "thrust_max");
        p = {}, p.thrust_min = -1, expect_rejected(p, "thrust_min");
        p = {}, p.mass = 1e300, expect_rejected(p, "mass");
        p = {}, p.gravity = 1e300, expect_rejected(p, "gravity");
        p = {}, p.tilt_max = 1.5, expect_rejected(p, "tilt_max");
    }
}

// The outer loop with plain FLC axes, k1 = k2 = 1: each axis' command is its position error.
PositionController plain_outer(double tilt_max = 35 * deg, double thrust_min = unset,
                               double thrust_max = unset) {
    PositionControllerParams p;
    p.tilt_max = tilt_max;
    p.thrust_min = thrust_min;
    p.thrust_max = thrust_max;
    p.body_rate_terms = false;
    PositionController c;
    EXPECT_TRUE(c.configure(p, FlcParams{}, FlcParams{}, FlcParams{}).ok);
    return c;
}

double total_tilt(const AttitudeThrustCommand& c) {
    return std::acos(std::cos(c.roll) * std::cos(c.pitch));
}

TEST(PositionControlTest, TotalTiltIsLimitedNotEachAngle) {
    // the fuzzer's case: roll and pitch each held to 35 deg gave a total tilt of 47.9 deg
    PositionController c = plain_outer();
    PositionReference ref;
    ref.position[0] = 100, ref.position[1] = -100;
    const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
    ASSERT_EQ(cmd.status, StepStatus::ok);
    EXPECT_TRUE(cmd.tilt_limited);
    EXPECT_NEAR(total_tilt(cmd), 35 * deg, 1e-9);
    EXPECT_LT(std::fabs(cmd.roll), 35 * deg);
    EXPECT_LT(std::fabs(cmd.pitch), 35 * deg);
}

TEST(PositionControlTest, TiltLimitKeepsTheDirectionOfTheHorizontalForce) {
    for (double angle = -M_PI; angle < M_PI; angle += 0.3) {
        for (double size : {5.0, 50.0, 5000.0}) {
            PositionController c = plain_outer();
            PositionReference ref;
            ref.position[0] = size * std::cos(angle), ref.position[1] = size * std::sin(angle);
            const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
            ASSERT_EQ(cmd.status, StepStatus::ok);
            EXPECT_LE(total_tilt(cmd), 35 * deg + 1e-12);
            // the thrust axis of eqs. 39-40, (sin theta, -sin phi cos theta), along (a_x, a_y)
            const double hx = std::sin(cmd.pitch), hy = -std::sin(cmd.roll) * std::cos(cmd.pitch);
            const double ax = cmd.axis[0].command, ay = cmd.axis[1].command;
            EXPECT_NEAR(hx * ay - hy * ax, 0.0, 1e-9 * std::hypot(ax, ay));  // parallel
            EXPECT_GT(hx * ax + hy * ay, 0.0);                               // same sense
            if (cmd.tilt_limited) {
                EXPECT_NEAR(total_tilt(cmd), 35 * deg, 1e-9);
            }
        }
    }
}

TEST(PositionControlTest, SmallTiltIsEqs39And40Unchanged) {
    PositionController c = plain_outer();
    PositionReference ref;
    ref.position[0] = 1.0, ref.position[1] = 0.5;
    const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
    EXPECT_FALSE(cmd.tilt_limited);
    bool limited = false;
    const double pitch = desired_pitch({}, 1.0, 9.81, 35 * deg, limited);
    EXPECT_DOUBLE_EQ(cmd.pitch, pitch);
    EXPECT_DOUBLE_EQ(cmd.roll, desired_roll({}, 0.5, pitch, 9.81, 35 * deg, limited));
}

TEST(PositionControlTest, TiltLimitWithBodyRateTerms) {
    PositionControllerParams p;  // body-rate terms on
    PositionController c;
    ASSERT_TRUE(c.configure(p, FlcParams{}, FlcParams{}, FlcParams{}).ok);
    VehicleEstimate est;
    est.rates[0] = 1e5, est.rates[1] = -1e5, est.rates[2] = 1e4;
    est.velocity[0] = 1e5, est.velocity[1] = 3e4, est.velocity[2] = -1e5;
    est.roll = 0.2, est.pitch = -0.3;
    const AttitudeThrustCommand cmd = c.update(est, {}, 0.01);
    ASSERT_EQ(cmd.status, StepStatus::ok);
    EXPECT_TRUE(cmd.tilt_limited);
    EXPECT_NEAR(total_tilt(cmd), p.tilt_max, 1e-9);
}

TEST(PositionControlTest, ThrustStaysWithinItsLimits) {
    const double m = 1.875, g = 9.81;
    for (double z_ref : {-1e5, -50.0, 0.0, 50.0, 1e5}) {
        PositionController c = plain_outer(35 * deg, 0.1 * m * g, 1.95 * m * g);
        PositionReference ref;
        ref.position[2] = z_ref;
        const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
        EXPECT_GE(cmd.thrust, 0.1 * m * g);
        EXPECT_LE(cmd.thrust, 1.95 * m * g);
        EXPECT_EQ(cmd.thrust_limited, std::fabs(z_ref) >= 50.0);
    }
    // the held thrust before the first update is inside the limits too
    PositionController low = plain_outer(35 * deg, 1.0, 2.0);
    VehicleEstimate bad;
    bad.position[0] = nan_v;
    EXPECT_EQ(low.update(bad, {}, 0.01).thrust, 2.0);
}

TEST(PositionControlTest, RejectedInputsAndDtLeaveEveryAxisUntouched) {
    PositionController c = plain_outer();
    EXPECT_EQ(c.update({}, {}, 1e-310).status, StepStatus::rejected_dt);
    EXPECT_EQ(c.update({}, {}, 2.0).status, StepStatus::rejected_dt);
    VehicleEstimate est;
    est.rates[1] = 1e155;  // rates times velocities of 1e155 once gave NaN thrust, status ok
    est.velocity[2] = 1e155;
    EXPECT_EQ(c.update(est, {}, 0.01).status, StepStatus::rejected_measurement);
    // within input_max on each axis, but beyond it once rotated into the yaw frame: the y axis
    // rejects after x has stepped, and no axis may be left half-updated
    VehicleEstimate rotated;
    rotated.position[0] = rotated.position[1] = input_max;
    rotated.yaw = -M_PI / 4;
    const AttitudeThrustCommand cmd = c.update(rotated, {}, 0.01);
    EXPECT_NE(cmd.status, StepStatus::ok);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(c.axis(i).counters().steps, 0u);
    EXPECT_EQ(c.rejected(), 4u);
    EXPECT_TRUE(std::isfinite(cmd.thrust));
}

}  // namespace
