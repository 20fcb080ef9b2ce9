// The fixed-rotor airframes (quadrotor X, hexarotor X): their wrench against Newton-Euler
// written independently (r x F per rotor), their allocation and its saturation priorities, and
// closed-loop flights of every law.
#include <gtest/gtest.h>

#include <cmath>

#include "slflc/sim/flight.hpp"

namespace {

using namespace slflc::sim;

const Airframe fixed_airframes[] = {Airframe::quad_x, Airframe::hex_x};

// sum over rotors of r_i x (0, 0, T_i) plus each rotor's drag torque, from the body-frame
// positions alone: the physics the effectiveness matrix must reproduce
BodyWrench newton_euler(const TricopterParams& p, const double speed[]) {
    BodyWrench w;
    for (int i = 0; i < rotor_count(p); ++i) {
        const double T = p.thrust_coefficient * speed[i] * speed[i];
        const Vec3 f{0, 0, T};
        w.force += f;
        w.torque += cross(rotor_position(p, i), f) + Vec3{0, 0, rotor_spin(p, i) * p.drag_torque_ratio * T};
    }
    return w;
}

TEST(Multirotor, TheGeneralWrenchIsTheTricoptersClosedFormAtZeroTilt) {
    const TricopterParams p;  // the tricopter: its rear rotor upright
    const double speed[max_rotors] = {110, 125, 131};
    const double ones[max_rotors] = {1, 1, 1, 1, 1, 1};
    const BodyWrench closed = rotor_wrench(p, speed, 0.0, 1.0, ones);
    const BodyWrench general = fixed_rotor_wrench(p, speed, ones);
    for (const auto& [a, b] : {std::pair{closed.force, general.force}, {closed.torque, general.torque}}) {
        EXPECT_NEAR(a.x, b.x, 1e-12);
        EXPECT_NEAR(a.y, b.y, 1e-12);
        EXPECT_NEAR(a.z, b.z, 1e-12);
    }
}

TEST(Multirotor, LayoutsAreSymmetricAndFollowPx4sMotorOrder) {
    for (Airframe a : fixed_airframes) {
        const TricopterParams p = airframe_preset(a);
        Vec3 centre{};
        double spin = 0.0;
        for (int i = 0; i < rotor_count(p); ++i) {
            centre += rotor_position(p, i);
            spin += rotor_spin(p, i);
            EXPECT_NEAR(norm(rotor_position(p, i)), p.arm_length, 1e-12);
        }
        EXPECT_NEAR(norm(centre), 0.0, 1e-12);  // no torque from equal thrusts
        EXPECT_EQ(spin, 0.0);                   // nor any yaw
    }
    // PX4 quad X: motor 1 front right, counter-clockwise; motor 3 front left, clockwise
    const TricopterParams q = airframe_preset(Airframe::quad_x);
    EXPECT_GT(rotor_position(q, 0).x, 0);
    EXPECT_LT(rotor_position(q, 0).y, 0);
    EXPECT_EQ(rotor_spin(q, 0), -1.0);
    EXPECT_GT(rotor_position(q, 2).y, 0);
    EXPECT_EQ(rotor_spin(q, 2), 1.0);
    // the X500's rotors sit at (+-0.174, +-0.174) m
    EXPECT_NEAR(std::fabs(rotor_position(q, 0).x), 0.174, 1e-12);
}

TEST(Multirotor, AllocationMeetsAFeasibleWrenchExactly) {
    for (Airframe a : fixed_airframes) {
        const TricopterParams p = airframe_preset(a);
        const double T = p.mass * standard_gravity;
        for (const Vec3& tau : {Vec3{0.3, -0.2, 0.05}, Vec3{-0.5, 0.4, -0.1}, Vec3{}}) {
            const MixerResult m = mix(p, T, tau);
            EXPECT_FALSE(m.saturated);
            const BodyWrench w = newton_euler(p, m.command.rotor_speed);
            EXPECT_NEAR(w.force.z, T, 1e-9);
            EXPECT_NEAR(w.torque.x, tau.x, 1e-9);
            EXPECT_NEAR(w.torque.y, tau.y, 1e-9);
            EXPECT_NEAR(w.torque.z, tau.z, 1e-9);
        }
    }
}

TEST(Multirotor, SaturationGivesUpYawFirstThenRollAndPitchButKeepsThrust) {
    for (Airframe a : fixed_airframes) {
        const TricopterParams p = airframe_preset(a);
        const double T = p.mass * standard_gravity;
        const double tmin = p.thrust_coefficient * p.rotor_speed_min * p.rotor_speed_min;
        const double tmax = p.thrust_coefficient * p.rotor_speed_max * p.rotor_speed_max;
        // far more yaw than the rotors' drag can give: thrust, roll and pitch met, yaw reduced
        const Vec3 yaw_heavy{0.2, -0.1, 50.0};
        const MixerResult y = mix(p, T, yaw_heavy);
        EXPECT_TRUE(y.saturated);
        EXPECT_EQ(y.torque_scale, 1.0);
        EXPECT_GT(y.yaw_scale, 0.0);
        EXPECT_LT(y.yaw_scale, 1.0);
        BodyWrench w = newton_euler(p, y.command.rotor_speed);
        EXPECT_NEAR(w.force.z, T, 1e-9);
        EXPECT_NEAR(w.torque.x, 0.2, 1e-9);
        EXPECT_NEAR(w.torque.y, -0.1, 1e-9);
        EXPECT_NEAR(w.torque.z, 50.0 * y.yaw_scale, 1e-9);
        // a roll demand beyond the rotors: yaw dropped, roll and pitch scaled, thrust kept
        const MixerResult r = mix(p, T, {100.0, 20.0, 0.3});
        EXPECT_EQ(r.yaw_scale, 0.0);
        EXPECT_GT(r.torque_scale, 0.0);
        EXPECT_LT(r.torque_scale, 1.0);
        w = newton_euler(p, r.command.rotor_speed);
        EXPECT_NEAR(w.force.z, T, 1e-9);
        EXPECT_NEAR(w.torque.x / w.torque.y, 100.0 / 20.0, 1e-9);  // the direction kept
        for (int i = 0; i < rotor_count(p); ++i) {
            const double t = p.thrust_coefficient * r.command.rotor_speed[i] * r.command.rotor_speed[i];
            EXPECT_GE(t, tmin - 1e-9);
            EXPECT_LE(t, tmax + 1e-9);
        }
    }
}

TEST(Multirotor, HoverIsAnEquilibrium) {
    for (Airframe a : fixed_airframes) {
        TricopterParams p = airframe_preset(a);
        const TricopterState s = hover_state(p, {0, 0, 1.5});
        ActuatorCommand hold;
        for (int i = 0; i < max_rotors; ++i) hold.rotor_speed[i] = s.rotor_speed[i];
        TricopterState t = s;
        for (int i = 0; i < 600; ++i) t = rk4_step(p, t, hold, {}, 1.0 / 600);
        EXPECT_NEAR(t.position.z, 1.5, 1e-9);
        EXPECT_NEAR(norm(t.position - Vec3{0, 0, 1.5}), 0, 1e-9);
        EXPECT_NEAR(norm(t.rates), 0, 1e-9);
        for (int i = rotor_count(p); i < max_rotors; ++i) EXPECT_EQ(t.rotor_speed[i], 0.0);
    }
}

TEST(Multirotor, EveryLawFliesTheEightShapeOnEveryAirframe) {
    for (Airframe a : fixed_airframes) {
        for (int law = 0; law < int(std::size(slflc::law_names)); ++law) {
            FlightConfig cfg;
            cfg.vehicle = airframe_preset(a);
            cfg.position = position_controller_params(ControllerSettings{}, cfg.vehicle.mass);
            for (int axis = 0; axis < 3; ++axis) cfg.axes[axis] = axis_params(ControllerSettings{}, law, axis);
            cfg.duration = 20.0;
            cfg.trajectory.kind = TrajectoryKind::figure_eight;
            const FlightLog log = simulate_flight(cfg);
            ASSERT_EQ(log.status, ExitStatus::completed) << airframes[int(a)].key << " "
                                                          << slflc::law_names[law].key << ": "
                                                          << log.exit_status;
            double worst = 0.0;
            const auto& rec = log.record;
            const std::vector<double>&x = rec.column("x"), &xr = rec.column("x_ref"),
                                   &y = rec.column("y"), &yr = rec.column("y_ref"),
                                   &z = rec.column("z"), &zr = rec.column("z_ref");
            ASSERT_GT(x.size(), 1000u);
            for (std::size_t i = 0; i < x.size(); ++i)
                worst = std::max(worst, std::hypot(x[i] - xr[i], y[i] - yr[i], z[i] - zr[i]));
            for (double w4 : rec.column("rotor4")) EXPECT_TRUE(std::isfinite(w4));
            for (double w5 : rec.column("rotor5")) EXPECT_EQ(std::isnan(w5), a == Airframe::quad_x);
            EXPECT_LT(worst, 0.25) << airframes[int(a)].key << " " << slflc::law_names[law].key;
        }
    }
}

TEST(Multirotor, AnUnknownAirframeIsRefused) {
    TricopterParams p;
    p.airframe = static_cast<Airframe>(7);
    const slflc::ConfigCheck c = check(p);
    EXPECT_FALSE(c);
    EXPECT_STREQ(c.field, "vehicle.airframe");
}

}  // namespace
