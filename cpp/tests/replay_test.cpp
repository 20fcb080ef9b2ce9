// A replay of logged commands through the simulated vehicle in windows (`slflc identify`): a
// window that ends in a crash or divergence must not carry it into the next one.
#include <gtest/gtest.h>

#include <cmath>

#include "slflc/sim/flight.hpp"

namespace {

using namespace slflc::sim;

slflc::AttitudeThrustCommand hover(const FlightConfig& c, double scale) {
    slflc::AttitudeThrustCommand u{};
    u.thrust = scale * c.vehicle.mass * standard_gravity;
    return u;
}

TEST(Replay, PlaceAtRestClearsACrash) {
    FlightConfig c;
    SimulatedVehicle v(c);
    v.place_at_rest({0.0, 0.0, -0.05});  // a window starting at an EKF origin just below ground
    EXPECT_FALSE(v.step(hover(c, 1.0)));
    EXPECT_EQ(v.status(), ExitStatus::crashed);
    v.place_at_rest({0.0, 0.0, 2.0});
    EXPECT_TRUE(v.running());
    EXPECT_EQ(v.status(), ExitStatus::running);
    for (int k = 0; k < 200; ++k) ASSERT_TRUE(v.step(hover(c, 1.0))) << v.exit_status();
    EXPECT_NEAR(v.state().position.z, 2.0, 0.05);  // hovering again, not stuck in the crash
}

TEST(Replay, PlaceAtRestClearsADivergenceAndMovesTheGuard) {
    FlightConfig c;
    SimulatedVehicle v(c);
    const Vec3 start = v.state().position;
    v.place_at_rest({start.x + 60.0, start.y, start.z});  // 60 m from the trajectory's start
    EXPECT_TRUE(v.step(hover(c, 1.0))) << v.exit_status();  // the guard is measured from here
    v.place_at_rest({start.x + 60.0, start.y, start.z});
    // climb until the guard trips 50 m above the window's start
    while (v.step(hover(c, 1.5))) {
    }
    EXPECT_EQ(v.status(), ExitStatus::diverged) << v.exit_status();
    EXPECT_NEAR(v.state().position.z - start.z, 50.0, 1.0);
    v.place_at_rest({start.x, start.y, start.z});
    EXPECT_TRUE(v.running());
    EXPECT_TRUE(v.step(hover(c, 1.0))) << v.exit_status();
}

TEST(Replay, PlaceAtStartsAtTheLoggedAttitudeAndVelocity) {
    FlightConfig c;
    SimulatedVehicle v(c);
    v.place_at({0.0, 0.0, 3.0}, {1.0, -0.5, 0.2}, {0.1, -0.05, 0.3});
    const Euler e = to_euler(v.state().attitude);
    EXPECT_NEAR(e.roll, 0.1, 1e-12);
    EXPECT_NEAR(e.pitch, -0.05, 1e-12);
    EXPECT_NEAR(e.yaw, 0.3, 1e-12);
    EXPECT_DOUBLE_EQ(v.state().velocity.x, 1.0);
    const slflc::VehicleEstimate est = v.estimate();  // the sensors start from the same state
    EXPECT_NEAR(est.velocity[1], -0.5, 1e-12);
    EXPECT_NEAR(est.roll, 0.1, 1e-12);
    // held at that attitude, the vehicle keeps it: the set-point starts where the vehicle is
    slflc::AttitudeThrustCommand u = hover(c, 1.0);
    u.roll = 0.1, u.pitch = -0.05, u.yaw = 0.3;
    for (int k = 0; k < 100; ++k) ASSERT_TRUE(v.step(u));
    EXPECT_NEAR(to_euler(v.state().attitude).roll, 0.1, 0.01);
}

}  // namespace
