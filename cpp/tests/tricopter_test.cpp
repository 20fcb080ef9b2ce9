// Physics of the tricopter model, its mixer, its disturbance models and its closed loop.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <variant>

#include "slflc/sim/flight.hpp"

namespace {

using namespace slflc::sim;

TricopterParams no_drag() {
    TricopterParams p;
    p.quadratic_drag = {0, 0, 0};
    p.linear_drag = 0;
    p.rotor_speed_min = 0;
    return p;
}

TEST(Tricopter, FallsAtGWithRotorsOff) {
    const TricopterParams p = no_drag();
    TricopterState s;
    s.position = {0, 0, 100};
    const ActuatorCommand off{};
    const double h = 1.0 / 600;
    for (int i = 0; i < 600; ++i) s = rk4_step(p, s, off, {}, h);
    EXPECT_NEAR(s.velocity.z, -standard_gravity, 1e-9);
    EXPECT_NEAR(s.position.z, 100 - 0.5 * standard_gravity, 1e-9);
    EXPECT_NEAR(s.velocity.x, 0, 1e-12);
}

TEST(Tricopter, HoverNeedsMg) {
    const TricopterParams p = no_drag();
    const TricopterState s = hover_state(p, {0, 0, 1.5});
    const double ones[3] = {1, 1, 1};
    const BodyWrench w = rotor_wrench(p, s.rotor_speed, std::sin(s.tilt), std::cos(s.tilt), ones);
    EXPECT_NEAR(w.force.z, p.mass * standard_gravity, 1e-9);
    EXPECT_NEAR(w.torque.x, 0, 1e-9);
    EXPECT_NEAR(w.torque.y, 0, 1e-9);
    EXPECT_NEAR(w.torque.z, 0, 1e-9);
    // Kf in rev/s: the front rotors hover near 7,700 rpm, the rear one near 6,200 rpm
    EXPECT_NEAR(s.rotor_speed[1] * 60, 7700, 150);
    EXPECT_NEAR(s.rotor_speed[0] * 60, 6200, 150);
    // the rear tilt cancels the drag torque: mu = -atan(kappa / l1)
    EXPECT_NEAR(s.tilt, -std::atan(p.drag_torque_ratio / p.arm_rear), 1e-3);
    // and it stays put (the side force of the tilted rotor is a small drift)
    ActuatorCommand hold;
    for (int i = 0; i < 3; ++i) hold.rotor_speed[i] = s.rotor_speed[i];
    hold.tilt = s.tilt;
    TricopterState t = s;
    for (int i = 0; i < 600; ++i) t = rk4_step(p, t, hold, {}, 1.0 / 600);
    EXPECT_NEAR(t.position.z, 1.5, 1e-9);
    EXPECT_NEAR(norm(t.rates), 0, 1e-9);
}

TEST(Mixer, InvertsTheWrench) {
    const TricopterParams p;
    const double ones[3] = {1, 1, 1};
    for (double T : {12.0, 18.4, 25.0})
        for (const Vec3& tau : {Vec3{0.1, -0.2, 0.03}, Vec3{-0.3, 0.1, -0.02}, Vec3{}}) {
            const MixerResult m = mix(p, T, tau);
            ASSERT_FALSE(m.saturated);
            const BodyWrench w =
                rotor_wrench(p, m.command.rotor_speed, std::sin(m.command.tilt),
                             std::cos(m.command.tilt), ones);
            EXPECT_NEAR(w.force.z, T, 1e-9);
            EXPECT_NEAR(w.torque.x, tau.x, 1e-9);
            EXPECT_NEAR(w.torque.y, tau.y, 1e-9);
            EXPECT_NEAR(w.torque.z, tau.z, 1e-9);
        }
}

TEST(Mixer, SaturationKeepsThrustAndLimits) {
    const TricopterParams p;
    const MixerResult m = mix(p, 18.4, {5.0, 0.0, 0.0});  // far beyond the roll authority
    EXPECT_TRUE(m.saturated);
    EXPECT_LT(m.torque_scale, 1.0);
    for (int i = 0; i < rotor_count(p); ++i) {
        const double w = m.command.rotor_speed[i];
        EXPECT_GE(w, p.rotor_speed_min);
        EXPECT_LE(w, p.rotor_speed_max);
    }
    const double ones[3] = {1, 1, 1};
    const BodyWrench w = rotor_wrench(p, m.command.rotor_speed, std::sin(m.command.tilt),
                                      std::cos(m.command.tilt), ones);
    EXPECT_NEAR(w.force.z, 18.4, 0.05);
    EXPECT_GT(w.torque.x, 0.0);  // still rolls the right way
}

TEST(Tricopter, EnergyAndMomentumAreConservedWithoutInputs) {
    TricopterParams p = no_drag();
    TricopterState s;
    s.position = {0, 0, 50};
    s.velocity = {1.0, -2.0, 3.0};
    s.rates = {2.0, -1.0, 3.0};  // tumbling: exercises omega x J omega
    const ActuatorCommand off{};
    const auto energy = [&](const TricopterState& x) {
        const Vec3 J = p.inertia;
        return 0.5 * p.mass * dot(x.velocity, x.velocity) + p.mass * standard_gravity * x.position.z +
               0.5 * (J.x * x.rates.x * x.rates.x + J.y * x.rates.y * x.rates.y +
                      J.z * x.rates.z * x.rates.z);
    };
    const auto momentum = [&](const TricopterState& x) {
        return rotate(x.attitude, hadamard(p.inertia, x.rates));  // world frame
    };
    const double e0 = energy(s);
    const Vec3 l0 = momentum(s);
    for (int i = 0; i < 1200; ++i) s = rk4_step(p, s, off, {}, 1.0 / 600);
    EXPECT_NEAR(energy(s), e0, 1e-7 * std::fabs(e0));
    EXPECT_NEAR(norm(momentum(s) - l0), 0.0, 1e-7);
}

TEST(Disturbances, GroundEffectRatio) {
    EXPECT_NEAR(ground_effect_factor(0.125, 0.127), 1.0 / (1.0 - std::pow(0.127 / 0.5, 2)), 1e-12);
    EXPECT_NEAR(ground_effect_factor(0.125, 0.127), 1.069, 0.001);  // +6.9 % at 0.125 m
    EXPECT_LT(ground_effect_factor(1.0, 0.127), 1.0011);            // negligible above 1 m
    EXPECT_NEAR(ground_effect_factor(0.0, 0.127), 4.0 / 3.0, 1e-12);  // held below R/2
}

TEST(Disturbances, JetSpeedAtTheOriginAndDecay) {
    FanParams f;  // 2.2 m along +x, blowing -x
    f.position = {2.2, 0.0, 0.9};
    f.direction = {-1.0, 0.0, 0.0};
    const Vec3 at_origin = fan_wind(f, {0, 0, f.position.z});
    EXPECT_NEAR(at_origin.x, -4.5, 1e-9);
    EXPECT_GT(std::fabs(fan_wind(f, {1.0, 0, f.position.z}).x), 4.5);  // stronger nearer the fan
    EXPECT_LT(std::fabs(fan_wind(f, {-1.0, 0, f.position.z}).x), 4.5);
    EXPECT_LT(std::fabs(fan_wind(f, {0, 0, f.position.z + 1.5}).x), 0.01 * 4.5);  // out of the jet
    EXPECT_EQ(norm(fan_wind(f, {3.0, 0, f.position.z})), 0.0);  // behind the fan
}

TEST(Disturbances, DropChangesMassAtItsTimeOnly) {
    const std::vector<MassDrop> drops{{10.0, 0.086}, {20.0, 0.114}};
    EXPECT_DOUBLE_EQ(mass_at(1.875, drops, 9.999), 1.875);
    EXPECT_DOUBLE_EQ(mass_at(1.875, drops, 10.0), 1.875 - 0.086);
    EXPECT_DOUBLE_EQ(mass_at(1.875, drops, 19.99), 1.875 - 0.086);
    EXPECT_DOUBLE_EQ(mass_at(1.875, drops, 25.0), 1.875 - 0.2);
}

TEST(Trajectory, DerivativesMatchFiniteDifferences) {
    for (TrajectoryKind kind : {TrajectoryKind::figure_eight, TrajectoryKind::circle_ground,
                                TrajectoryKind::vertical_sine}) {
        TrajectoryParams p;
        p.kind = kind;
        p.center = {0, 0, 0.8};
        const double h = 1e-5;
        for (double t : {0.5, 1.7, 3.3, 6.1, 9.9, 12.4}) {
            const ReferenceSample a = evaluate(p, t - h), b = evaluate(p, t + h), c = evaluate(p, t);
            EXPECT_NEAR(norm((b.position - a.position) * (0.5 / h) - c.velocity), 0, 1e-6);
            EXPECT_NEAR(norm((b.velocity - a.velocity) * (0.5 / h) - c.acceleration), 0, 1e-4);
        }
        const ReferenceSample start = evaluate(p, 0.0);
        EXPECT_EQ(norm(start.velocity), 0.0);  // starts at rest
    }
}

FlightConfig eight_shape(slflc::AxisParams x, slflc::AxisParams y, slflc::AxisParams z) {
    FlightConfig c;
    c.duration = 30;
    c.trajectory.kind = TrajectoryKind::figure_eight;
    c.axes[0] = x;
    c.axes[1] = y;
    c.axes[2] = z;
    return c;
}

double mean_euclidean(const FlightLog& log) {
    double sum = 0;
    const auto n = log.record.column("time").size();
    for (std::size_t i = 0; i < n; ++i) {
        const double dx = log.record.column("x")[i] - log.record.column("x_ref")[i];
        const double dy = log.record.column("y")[i] - log.record.column("y_ref")[i];
        const double dz = log.record.column("z")[i] - log.record.column("z_ref")[i];
        sum += std::sqrt(dx * dx + dy * dy + dz * dz);
    }
    return sum / n;
}

double tail_mean(const std::vector<double>& v, std::size_t n) {
    double sum = 0;
    for (std::size_t i = v.size() - n; i < v.size(); ++i) sum += v[i];
    return sum / n;
}

TEST(Flight, FlcHoverOffsetIsTheTiltSideForceOverK1) {
    // The rear rotor's yaw-trim tilt pushes sideways with T1 sin(mu); FLC without an offset then
    // hovers displaced by d / k1 (eq. 6 at rest), the paper's Remark 2.
    FlightConfig c;
    c.duration = 20;
    const FlightLog log = simulate_flight(c);
    ASSERT_EQ(log.exit_status, "completed: reached the end time");
    const TricopterState trim = hover_state(c.vehicle, {0, 0, 1.5});
    const double side = c.vehicle.thrust_coefficient * trim.rotor_speed[0] * trim.rotor_speed[0] *
                        std::sin(trim.tilt) / c.vehicle.mass;
    const double k_y = std::get<slflc::FlcParams>(c.axes[1]).k1;
    EXPECT_NEAR(tail_mean(log.record.column("y"), 500), side / k_y, 0.1 * std::fabs(side / k_y));
    EXPECT_NEAR(tail_mean(log.record.column("x"), 500), 0.0, 0.003);
    EXPECT_NEAR(tail_mean(log.record.column("z"), 500), 1.5, 0.003);
    EXPECT_LT(mean_euclidean(log), 0.05);  // the bound we state for FLC's hover
}

TEST(Flight, SlflcHoverLearnsTheSideForce) {
    FlightConfig c;
    c.duration = 40;
    for (int i = 0; i < 3; ++i) {
        slflc::SlflcParams p;
        const auto& f = std::get<slflc::FlcParams>(c.axes[i]);
        p.k1_des = p.k1_initial = f.k1;
        p.k2_des = p.k2_initial = f.k2;
        p.alpha1 = p.alpha2 = 0.02;
        p.alpha_d = 0.3;
        p.limits.acceleration_filter_tau = 0.05;
        c.axes[i] = p;
    }
    const FlightLog log = simulate_flight(c);
    ASSERT_EQ(log.exit_status, "completed: reached the end time");
    EXPECT_NEAR(tail_mean(log.record.column("y"), 1000), 0.0, 0.005);  // offset learnt away
}

TEST(Flight, SensorFaultsAreRejectedAndCounted) {
    FlightConfig c;
    c.duration = 10;
    c.mocap.fault_probability = 0.05;
    const FlightLog log = simulate_flight(c);
    EXPECT_EQ(log.exit_status, "completed: reached the end time");
    EXPECT_GT(log.sensor_faults, 0u);
    EXPECT_GT(log.rejected_estimates, 0u);
    for (double thrust : log.record.column("thrust_cmd")) ASSERT_TRUE(std::isfinite(thrust));
    EXPECT_LT(mean_euclidean(log), 0.05);
}

TEST(Flight, InvalidAxisConfigurationIsReportedNotFlown) {
    FlightConfig c = eight_shape(slflc::FlcParams{-1, 1, 0, {}}, slflc::FlcParams{},
                                 slflc::FlcParams{});
    const FlightLog log = simulate_flight(c);
    EXPECT_EQ(log.status, ExitStatus::invalid_configuration);
    EXPECT_EQ(log.exit_status.rfind("x.k1", 0), 0u) << log.exit_status;
}

}  // namespace

namespace {

TEST(Random, ZigguratNormalsHaveTheNormalMomentsAndTails) {
    slflc::sim::Random rng(42);
    const int n = 2000000;
    double sum = 0, sq = 0, fourth = 0;
    int beyond2 = 0, beyond3 = 0, beyond_r = 0;
    for (int i = 0; i < n; ++i) {
        const double x = rng.normal();
        ASSERT_TRUE(std::isfinite(x));
        sum += x;
        sq += x * x;
        fourth += x * x * x * x;
        beyond2 += std::fabs(x) > 2.0;
        beyond3 += std::fabs(x) > 3.0;
        beyond_r += std::fabs(x) > 3.442619855899;
    }
    EXPECT_NEAR(sum / n, 0.0, 0.003);
    EXPECT_NEAR(sq / n, 1.0, 0.004);
    EXPECT_NEAR(fourth / n, 3.0, 0.03);
    EXPECT_NEAR(beyond2 / double(n), 0.0455003, 0.0006);   // P(|X| > 2)
    EXPECT_NEAR(beyond3 / double(n), 0.0026998, 0.0001);   // P(|X| > 3)
    EXPECT_NEAR(beyond_r / double(n), 0.000576, 0.00006);  // the tail beyond the base layer
}

TEST(ControllerSettings, RefusalsNameTheScenarioKeyAndTheAxis) {
    ControllerSettings s;
    EXPECT_TRUE(check_controller(s, slflc::law_index("sl_flc")));
    s.integral_gains = {1.0, 1.0, 100.0};  // z: k_int above k1 k2 = 8 * 3.8 (eq. 9)
    const slflc::ConfigCheck c = check_controller(s, slflc::law_index("flc_i"));
    EXPECT_FALSE(c);
    EXPECT_EQ(std::string(c.message).rfind("controller.integral_gains (z, flc_i): must be below", 0), 0u)
        << c.message;
    ControllerSettings r;
    r.position_gains_desired = {4.5, 1e4, 8.0};  // y: b1 b2 = 21.8 < b3 = k1_des alpha_d (eq. 30)
    EXPECT_EQ(std::string(check_controller(r, slflc::law_index("sl_flc")).message).rfind("controller.disturbance_learning_rates (y, sl_flc)", 0), 0u);
    EXPECT_TRUE(check_controller(r, slflc::law_index("flc")));  // FLC flies k1 = 1e4 (no eq. 30)
}

// The registry fills every law from its own settings table: the law of axis_params() is the
// registry's law at that index, and its fields come from the scenario keys the table names.
TEST(ControllerSettings, EveryLawOfTheRegistryGetsItsOwnParameters) {
    ControllerSettings s;
    s.observer_gains = {3.0, 4.0, 5.0};
    s.indi_filter_bandwidth = {11.0, 12.0, 13.0};
    for (int law = 0; law < int(slflc::Laws::size); ++law)
        for (int axis = 0; axis < 3; ++axis) {
            const slflc::AxisParams p = axis_params(s, law, axis);
            EXPECT_EQ(int(p.index()), law) << slflc::law_names[law].key;
            EXPECT_TRUE(check_controller(s, law)) << slflc::law_names[law].key;
        }
    EXPECT_EQ(std::get<slflc::DobFlcParams>(axis_params(s, slflc::law_index("dob_flc"), 1)).observer_gain, 4.0);
    EXPECT_EQ(std::get<slflc::IndiParams>(axis_params(s, slflc::law_index("indi"), 2)).filter_bandwidth, 13.0);
    // FLC-I's unset k_int is 10 % of k1 k2; the PID-equivalent is SL-FLC's, frozen (eq. 29)
    EXPECT_DOUBLE_EQ(std::get<slflc::FlcIParams>(axis_params(s, slflc::law_index("flc_i"), 2)).k_int,
                     0.1 * s.position_gains_desired.z * s.velocity_gains_desired.z);
    const auto pid = std::get<slflc::PidEquivalentParams>(axis_params(s, slflc::law_index("pid_equivalent"), 0));
    const auto sl = std::get<slflc::SlflcParams>(axis_params(s, slflc::law_index("sl_flc"), 0));
    EXPECT_EQ(pid.k1_des, sl.k1_des);
    EXPECT_EQ(pid.alpha_d, sl.alpha_d);
}

TEST(ControllerSettings, DefaultFlightConfigFliesTheScenarioDefaults) {
    const FlightConfig cfg;
    const double m = TricopterParams{}.mass;
    EXPECT_DOUBLE_EQ(cfg.position.thrust_max, 1.95 * m * standard_gravity);
    EXPECT_DOUBLE_EQ(cfg.position.thrust_min, 0.1 * m * standard_gravity);
    EXPECT_DOUBLE_EQ(std::get<slflc::FlcParams>(cfg.axes[2]).k1, 8.0);  // eq. 45, z
    EXPECT_DOUBLE_EQ(std::get<slflc::FlcParams>(cfg.axes[0]).limits.acceleration_filter_tau, 0.05);
}

}  // namespace
