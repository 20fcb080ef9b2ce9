// The unmodelled dynamics' mechanisms: the offboard link's delay line, the Gauss-Markov
// vibration, the thrust factor, and that all of it off leaves a flight unchanged to the bit.
#include <gtest/gtest.h>

#include <cmath>

#include "slflc/sim/flight.hpp"

namespace {

using namespace slflc::sim;

TEST(Unmodelled, DelayLineDeliversInOrderWhenDue) {
    DelayLine<double, 8> line;
    line.push(0.03, 1.0);
    line.push(0.02, 2.0);  // due before the first: held back, a link does not reorder
    double out = -1;
    EXPECT_FALSE(line.pop_due(0.025, out));
    EXPECT_TRUE(line.pop_due(0.03, out));
    EXPECT_EQ(out, 2.0);  // both came due; the newest wins
    for (int i = 0; i < 20; ++i) line.push(1.0 + i, i);  // overfull: the oldest dropped
    EXPECT_TRUE(line.pop_due(100.0, out));
    EXPECT_EQ(out, 19.0);
}

TEST(Unmodelled, VibrationHasItsStandardDeviationAndCorrelation) {
    Vibration v(0.3, 11);
    const double dt = 1.0 / 300;
    double sum2 = 0, lag = 0, prev = 0;
    const int n = 400000;
    for (int i = 0; i < n; ++i) {
        const double x = v.update(dt).x;
        sum2 += x * x;
        lag += x * prev;
        prev = x;
    }
    EXPECT_NEAR(std::sqrt(sum2 / n), 0.3, 0.01);
    EXPECT_NEAR(lag / sum2, std::exp(-dt / vibration_correlation_time), 0.01);
    Vibration off(0.0, 11);
    EXPECT_EQ(off.update(dt).x, 0.0);
}

TEST(Unmodelled, ThrustFactorFallsWithTheBatteryToItsFloor) {
    UnmodelledDynamics u;
    u.thrust_loss_per_minute = 0.1;
    u.rotor_thrust_mismatch = {0.05, 0.0, -0.02};
    EXPECT_NEAR(unmodelled_thrust_factor(u, 0, 60.0), 1.05 * 0.9, 1e-12);
    EXPECT_NEAR(unmodelled_thrust_factor(u, 2, 0.0), 0.98, 1e-12);
    EXPECT_NEAR(unmodelled_thrust_factor(u, 1, 3600.0), battery_thrust_floor, 1e-12);
    EXPECT_NEAR(unmodelled_thrust_factor(u, 4, 0.0), 1.0, 1e-12);  // rotors beyond the third
}

TEST(Unmodelled, AllOffLeavesTheFlightUnchangedToTheBit) {
    FlightConfig a;
    a.duration = 10.0;
    a.trajectory.kind = TrajectoryKind::figure_eight;
    FlightConfig b = a;
    b.unmodelled.dropout_duration = 0.5;  // settings of effects that are off
    b.unmodelled.level_wander_time = 9.0;
    const FlightLog la = simulate_flight(a), lb = simulate_flight(b);
    ASSERT_EQ(la.record.column("x").size(), lb.record.column("x").size());
    for (const char* name : {"x", "y", "z", "roll", "pitch"})
        EXPECT_EQ(la.record.column(name), lb.record.column(name)) << name;
}

TEST(Unmodelled, DropoutsHoldTheEstimate) {
    FlightConfig c;
    c.duration = 20.0;
    c.unmodelled.dropout_rate = 2.0;
    c.unmodelled.dropout_duration = 0.2;
    SimulatedVehicle v(c);
    slflc::AttitudeThrustCommand hold{};
    hold.thrust = c.vehicle.mass * standard_gravity;
    while (v.time() < 20.0 && v.step(hold)) {
    }
    // a Poisson count of about rate x (time not in a dropout) = 2 x 20 / (1 + 2 x 0.2)
    EXPECT_GT(v.mocap_dropouts(), 15u);
    EXPECT_LT(v.mocap_dropouts(), 45u);
}

}  // namespace

// The velocity estimate's noise: white by default (reads uncorrelated), an EKF's low-pass noise
// with a bandwidth (the correlation of reads dt apart is exp(-2 pi f dt)); its standard deviation
// is the key's either way. Measured as the difference from the same vehicle without the noise.
TEST(Unmodelled, VelocityNoiseIsWhiteOrGaussMarkovOfItsBandwidth) {
    for (const double bandwidth : {0.0, 0.5}) {
        FlightConfig quiet;
        quiet.duration = 100.0;
        FlightConfig noisy = quiet;
        noisy.unmodelled.velocity_noise = 0.05;
        noisy.unmodelled.velocity_noise_bandwidth = bandwidth;
        SimulatedVehicle a(quiet), b(noisy);
        slflc::AttitudeThrustCommand hold{};
        hold.thrust = quiet.vehicle.mass * standard_gravity;
        const double dt = 0.01;
        double sum2 = 0, lag = 0, prev = 0;
        int n = 0;
        bool flying = true;
        while (flying && a.time() < 100.0) {
            const double next = a.time() + dt;
            while (flying && a.time() < next - 1e-9) flying = a.step(hold) && b.step(hold);
            if (!flying) break;
            const double x = b.estimate().velocity[0] - a.estimate().velocity[0];
            sum2 += x * x;
            lag += x * prev;
            prev = x;
            ++n;
        }
        ASSERT_GT(n, 3000) << "held open loop, the vehicle must hover for 30 s at least";
        EXPECT_NEAR(std::sqrt(sum2 / n), 0.05, bandwidth > 0 ? 0.01 : 0.002) << bandwidth;
        const double expected = bandwidth > 0 ? std::exp(-2.0 * M_PI * bandwidth * dt) : 0.0;
        EXPECT_NEAR(lag / sum2, expected, 4.0 / std::sqrt(double(n))) << bandwidth;
    }
}
