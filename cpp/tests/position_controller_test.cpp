// The outer loop of Section V-A.2 on its own: eqs. 39-41 checked against the rigid-body physics
// they invert (eq. 35), every limit (total tilt as PX4's ControlMath::limitTilt, thrust min and
// max, both together) and its flag, every combination of set-point inputs, invalid estimates,
// yaw, the body-rate terms, and the core's Euler-to-quaternion conversion, in the manner of
// PX4's PositionControlTest (PX4-Autopilot src/modules/mc_pos_control/PositionControl/).
//
// The expected values are derived here, independently of the code under test: rotation matrices
// are built as products of elementary rotations, the body-axis acceleration of the commanded
// attitude and thrust comes from Newton's law in the body frame, and the axis commands of FLC
// (a = k1 e + k2 e' + r'') are computed by hand in the yaw-aligned frame.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "slflc/slflc.hpp"

namespace {

using namespace slflc;
constexpr double nan_v = std::numeric_limits<double>::quiet_NaN();
constexpr double inf_v = std::numeric_limits<double>::infinity();
constexpr double deg = M_PI / 180.0;
constexpr double g = 9.81;
constexpr double m = 1.875;

// ---- independent geometry -----------------------------------------------------------------

struct V3 {
    double x = 0, y = 0, z = 0;
};
V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V3 operator*(double s, V3 a) { return {s * a.x, s * a.y, s * a.z}; }
double dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
V3 cross(V3 a, V3 b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

struct M3 {
    double a[3][3] = {};
    V3 operator*(V3 v) const {
        return {a[0][0] * v.x + a[0][1] * v.y + a[0][2] * v.z,
                a[1][0] * v.x + a[1][1] * v.y + a[1][2] * v.z,
                a[2][0] * v.x + a[2][1] * v.y + a[2][2] * v.z};
    }
    M3 operator*(const M3& o) const {
        M3 r;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j)
                for (int k = 0; k < 3; ++k) r.a[i][j] += a[i][k] * o.a[k][j];
        return r;
    }
    M3 transposed() const {
        M3 r;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) r.a[i][j] = a[j][i];
        return r;
    }
};

// Elementary right-handed rotations (body -> world).
M3 rot_x(double t) {
    const double c = std::cos(t), s = std::sin(t);
    return {{{1, 0, 0}, {0, c, -s}, {0, s, c}}};
}
M3 rot_y(double t) {
    const double c = std::cos(t), s = std::sin(t);
    return {{{c, 0, s}, {0, 1, 0}, {-s, 0, c}}};
}
M3 rot_z(double t) {
    const double c = std::cos(t), s = std::sin(t);
    return {{{c, -s, 0}, {s, c, 0}, {0, 0, 1}}};
}
// The core's convention (position_controller.hpp, the simulator): R = Rz(yaw) Ry(pitch) Rx(roll).
M3 attitude(double roll, double pitch, double yaw) {
    return rot_z(yaw) * rot_y(pitch) * rot_x(roll);
}

// The rotation matrix of a unit quaternion (w, x, y, z), from the Rodrigues form
// R = (w^2 - |u|^2) I + 2 u u^T + 2 w [u]x.
M3 matrix_of(const Quaternion& q) {
    const V3 u{q.x, q.y, q.z};
    const double s = q.w * q.w - dot(u, u);
    const double uu[3] = {u.x, u.y, u.z};
    const double skew[3][3] = {{0, -u.z, u.y}, {u.z, 0, -u.x}, {-u.y, u.x, 0}};
    M3 r;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            r.a[i][j] = (i == j ? s : 0.0) + 2 * uu[i] * uu[j] + 2 * q.w * skew[i][j];
    return r;
}

void expect_same_matrix(const M3& a, const M3& b, double tol) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) EXPECT_NEAR(a.a[i][j], b.a[i][j], tol) << i << "," << j;
}

V3 v3(const double v[3]) { return {v[0], v[1], v[2]}; }
V3 world_to_yaw_frame(V3 v, double yaw) { return rot_z(yaw).transposed() * v; }

// Newton in the body frame (eq. 35): with V = R v_b, V' = (F/m) R e_z - g e_z gives
// v_b' = (F/m) e_z - g R^T e_z - omega x v_b. Gravity is projected through the commanded
// attitude; omega and v_b are the vehicle's (its body rates, and its world velocity in the body
// axes of its estimated attitude), as eqs. 39-41 assume. The result does not depend on yaw.
V3 body_acceleration(const AttitudeThrustCommand& cmd, const VehicleEstimate& est, double mass,
                     bool body_rate_terms = true) {
    const M3 r_cmd = attitude(cmd.roll, cmd.pitch, cmd.yaw);
    const V3 gravity_in_body = r_cmd.transposed() * V3{0, 0, -g};
    V3 a = (cmd.thrust / mass) * V3{0, 0, 1} + gravity_in_body;
    if (body_rate_terms) {
        const V3 v_b = attitude(est.roll, est.pitch, est.yaw).transposed() * v3(est.velocity);
        a = a - cross(v3(est.rates), v_b);
    }
    return a;
}

// The world acceleration of the commanded attitude (yaw `yaw`) and thrust, without rate terms.
V3 world_acceleration(const AttitudeThrustCommand& cmd, double yaw, double mass) {
    return (cmd.thrust / mass) * (attitude(cmd.roll, cmd.pitch, yaw) * V3{0, 0, 1}) +
           V3{0, 0, -g};
}

void expect_near(V3 got, V3 want, double tol) {
    EXPECT_NEAR(got.x, want.x, tol);
    EXPECT_NEAR(got.y, want.y, tol);
    EXPECT_NEAR(got.z, want.z, tol);
}

double total_tilt(const AttitudeThrustCommand& c) {
    // the angle between the commanded body z axis and the vertical, from the rotation matrix
    const V3 z_b = attitude(c.roll, c.pitch, c.yaw) * V3{0, 0, 1};
    return std::acos(z_b.z);
}

// ---- controllers --------------------------------------------------------------------------

struct Gains {
    double k1, k2;
};
// Distinct gains per axis, so that a mixed-up axis or term shows.
constexpr Gains gx{1.5, 0.5}, gy{2.0, 1.25}, gz{3.0, 4.0};

FlcParams flc(Gains k) {
    FlcParams p;
    p.k1 = k.k1;
    p.k2 = k.k2;
    return p;
}

PositionControllerParams outer_params(bool body_rate_terms = false, double tilt_max = 35 * deg,
                                      double thrust_min = unset, double thrust_max = unset) {
    PositionControllerParams p;
    p.mass = m;
    p.gravity = g;
    p.tilt_max = tilt_max;
    p.thrust_min = thrust_min;
    p.thrust_max = thrust_max;
    p.body_rate_terms = body_rate_terms;
    return p;
}

PositionController make(const PositionControllerParams& p) {
    PositionController c;
    EXPECT_TRUE(c.configure(p, flc(gx), flc(gy), flc(gz)).ok);
    return c;
}

// FLC's command by hand: a = k1 e1 + k2 e2 + r'' per axis, in the yaw-aligned frame of est.yaw.
V3 flc_command(const VehicleEstimate& est, const PositionReference& ref) {
    const double yaw = est.yaw;
    const V3 e1 = world_to_yaw_frame(v3(ref.position) - v3(est.position), yaw);
    const V3 e2 = world_to_yaw_frame(v3(ref.velocity) - v3(est.velocity), yaw);
    const V3 ff = world_to_yaw_frame(v3(ref.acceleration), yaw);
    return {gx.k1 * e1.x + gx.k2 * e2.x + ff.x, gy.k1 * e1.y + gy.k2 * e2.y + ff.y,
            gz.k1 * e1.z + gz.k2 * e2.z + ff.z};
}

V3 axis_commands(const AttitudeThrustCommand& c) {
    return {c.axis[0].command, c.axis[1].command, c.axis[2].command};
}

// Within limits: the command is finite, the total tilt at most tilt_max and the thrust inside
// [thrust_min (or 0), thrust_max].
void expect_inside_limits(const AttitudeThrustCommand& c, const PositionControllerParams& p) {
    ASSERT_TRUE(std::isfinite(c.roll) && std::isfinite(c.pitch) && std::isfinite(c.yaw) &&
                std::isfinite(c.thrust));
    EXPECT_LE(total_tilt(c), p.tilt_max + 1e-12);
    EXPECT_GE(c.thrust, is_set(p.thrust_min) ? p.thrust_min : 0.0);
    if (is_set(p.thrust_max)) {
        EXPECT_LE(c.thrust, p.thrust_max);
    }
}

// ---- eqs. 39-41 ---------------------------------------------------------------------------

TEST(Eqs39To41, HoverIsLevelAtMg) {
    PositionController c = make(outer_params());
    VehicleEstimate est;
    est.position[2] = 1.5;
    PositionReference ref;
    ref.position[2] = 1.5;
    const AttitudeThrustCommand cmd = c.update(est, ref, 0.01);
    ASSERT_EQ(cmd.status, StepStatus::ok);
    EXPECT_EQ(cmd.roll, 0.0);
    EXPECT_EQ(cmd.pitch, 0.0);
    EXPECT_EQ(cmd.yaw, 0.0);
    EXPECT_DOUBLE_EQ(cmd.thrust, m * g);
    EXPECT_FALSE(cmd.tilt_limited);
    EXPECT_FALSE(cmd.thrust_limited);
    expect_near(world_acceleration(cmd, 0.0, m), {0, 0, 0}, 1e-12);
}

TEST(Eqs39To41, PureXIsPositivePitch) {
    PositionController c = make(outer_params());
    PositionReference ref;
    ref.position[0] = 2.0;  // a_x = k1 e1 = 3 m/s^2
    const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
    ASSERT_EQ(cmd.status, StepStatus::ok);
    const double a_x = gx.k1 * 2.0;
    EXPECT_DOUBLE_EQ(cmd.axis[0].command, a_x);
    // eq. 39 by hand: g sin(theta) = a_x; no roll; eq. 41: F = m g cos(theta)
    EXPECT_NEAR(cmd.pitch, std::asin(a_x / g), 1e-15);
    EXPECT_GT(cmd.pitch, 0.0);  // positive pitch accelerates +x (eq. 35)
    EXPECT_EQ(cmd.roll, 0.0);
    EXPECT_NEAR(cmd.thrust, m * std::sqrt(g * g - a_x * a_x), 1e-12);
    expect_near(body_acceleration(cmd, {}, m), {a_x, 0, 0}, 1e-12);
    // the thrust axis leans towards +x
    EXPECT_GT((attitude(cmd.roll, cmd.pitch, 0) * V3{0, 0, 1}).x, 0.0);
}

TEST(Eqs39To41, PureYIsNegativeRoll) {
    PositionController c = make(outer_params());
    PositionReference ref;
    ref.position[1] = 2.0;  // a_y = 4 m/s^2
    const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
    ASSERT_EQ(cmd.status, StepStatus::ok);
    const double a_y = gy.k1 * 2.0;
    EXPECT_DOUBLE_EQ(cmd.axis[1].command, a_y);
    EXPECT_EQ(cmd.pitch, 0.0);
    EXPECT_NEAR(cmd.roll, -std::asin(a_y / g), 1e-15);  // positive roll accelerates -y
    EXPECT_NEAR(cmd.thrust, m * std::sqrt(g * g - a_y * a_y), 1e-12);
    expect_near(body_acceleration(cmd, {}, m), {0, a_y, 0}, 1e-12);
    EXPECT_GT((attitude(cmd.roll, cmd.pitch, 0) * V3{0, 0, 1}).y, 0.0);
}

TEST(Eqs39To41, CombinedAxesReproduceTheBodyAcceleration) {
    PositionController c = make(outer_params());
    PositionReference ref;
    ref.position[0] = 1.0, ref.position[1] = -0.8, ref.position[2] = 0.4;
    const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
    ASSERT_EQ(cmd.status, StepStatus::ok);
    ASSERT_FALSE(cmd.tilt_limited);
    const V3 a = flc_command({}, ref);
    expect_near(axis_commands(cmd), a, 1e-15);
    // eq. 39 then eq. 40 by hand, and eq. 41 with both angles
    const double pitch = std::asin(a.x / g);
    const double roll = std::asin(-a.y / (g * std::cos(pitch)));
    EXPECT_NEAR(cmd.pitch, pitch, 1e-15);
    EXPECT_NEAR(cmd.roll, roll, 1e-15);
    EXPECT_NEAR(cmd.thrust, m * (g * std::cos(roll) * std::cos(pitch) + a.z), 1e-12);
    expect_near(body_acceleration(cmd, {}, m), a, 1e-12);
}

TEST(Eqs39To41, Eq41HoldsTheBodyZAccelerationNotTheWorldVertical) {
    // The paper's eq. 41 gives F = m (g cos(phi) cos(theta) + a_z), the acceleration along the
    // body z axis; PX4 would command m g / cos(tilt) to keep the world vertical. With a pure x
    // command the world acceleration is R a = a_x (cos(theta), 0, -sin(theta)): the vehicle
    // sinks by a_x sin(theta) until the z axis' error builds up.
    PositionController c = make(outer_params());
    PositionReference ref;
    ref.position[0] = 2.0;
    const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
    const double a_x = cmd.axis[0].command;
    expect_near(world_acceleration(cmd, 0.0, m),
                {a_x * std::cos(cmd.pitch), 0, -a_x * std::sin(cmd.pitch)}, 1e-12);
}

TEST(Eqs39To41, YawAlignedFrameWithNonzeroYaw) {
    for (double yaw : {0.7, -2.4, M_PI}) {
        PositionController c = make(outer_params());
        VehicleEstimate est;
        est.yaw = yaw;
        PositionReference ref;
        ref.yaw = yaw;
        ref.position[0] = 0.9, ref.position[1] = 0.6, ref.position[2] = -0.2;
        const AttitudeThrustCommand cmd = c.update(est, ref, 0.01);
        ASSERT_EQ(cmd.status, StepStatus::ok);
        const V3 a = flc_command(est, ref);  // the error rotated into the vehicle's heading
        expect_near(axis_commands(cmd), a, 1e-14);
        EXPECT_EQ(cmd.yaw, yaw);
        expect_near(body_acceleration(cmd, est, m), a, 1e-12);
        // and in the world (no rate terms): V' = R v_b' with R of the vehicle's yaw
        expect_near(world_acceleration(cmd, yaw, m), attitude(cmd.roll, cmd.pitch, yaw) * a,
                    1e-12);
    }
}

TEST(Eqs39To41, WorldThrustDirectionIsTheCommandsToFirstOrder) {
    // Eqs. 39-40 invert the body-axis dynamics of eq. 35, so the world direction of the thrust
    // axis R e_z is (sin(theta) cos(phi), -sin(phi)) against the command's (a_x, a_y) / g: the
    // same along an axis, and off by a second-order twist (about phi theta / 2) on a diagonal.
    const auto direction_error = [](double a_x, double a_y) {
        PositionController c = make(outer_params(false, 79 * deg));
        PositionReference ref;
        ref.position[0] = a_x / gx.k1, ref.position[1] = a_y / gy.k1;
        const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
        const V3 z_b = attitude(cmd.roll, cmd.pitch, 0) * V3{0, 0, 1};
        return std::fabs(std::remainder(std::atan2(z_b.y, z_b.x) - std::atan2(a_y, a_x), 2 * M_PI));
    };
    EXPECT_LT(direction_error(3.0, 0.0), 1e-15);
    EXPECT_LT(direction_error(0.0, -3.0), 1e-15);
    EXPECT_LT(direction_error(-3.0, 0.0), 1e-15);
    const double small = direction_error(0.1 * g, 0.1 * g);  // 8 deg of tilt: 0.29 deg off
    const double large = direction_error(0.4 * g, 0.4 * g);  // 34 deg of tilt: 5.5 deg off
    EXPECT_NEAR(small, 0.29 * deg, 0.01 * deg);
    EXPECT_NEAR(large, 5.5 * deg, 0.1 * deg);
}

TEST(Eqs39To41, BodyRateTermsAreEq35sCoriolisTerms) {
    VehicleEstimate est;
    est.position[0] = 0.1, est.position[1] = -0.2, est.position[2] = 1.0;
    est.velocity[0] = 1.2, est.velocity[1] = -0.7, est.velocity[2] = 0.4;
    est.rates[0] = 0.3, est.rates[1] = -0.25, est.rates[2] = 0.5;
    est.roll = 0.1, est.pitch = -0.15, est.yaw = 0.8;
    PositionReference ref;
    ref.position[0] = 0.5, ref.position[2] = 1.2;
    ref.velocity[0] = 1.0, ref.velocity[1] = -0.5;
    ref.yaw = 0.8;

    PositionController on = make(outer_params(true));
    const AttitudeThrustCommand with = on.update(est, ref, 0.01);
    ASSERT_EQ(with.status, StepStatus::ok);
    ASSERT_FALSE(with.tilt_limited);
    const V3 a = flc_command(est, ref);
    expect_near(axis_commands(with), a, 1e-14);
    expect_near(body_acceleration(with, est, m, true), a, 1e-12);

    // off: the same estimate commands as if the vehicle did not rotate
    PositionController off = make(outer_params(false));
    const AttitudeThrustCommand without = off.update(est, ref, 0.01);
    expect_near(body_acceleration(without, est, m, false), a, 1e-12);
    VehicleEstimate still = est;
    still.rates[0] = still.rates[1] = still.rates[2] = 0.0;
    PositionController off_still = make(outer_params(false));
    const AttitudeThrustCommand reference = off_still.update(still, ref, 0.01);
    EXPECT_EQ(without.roll, reference.roll);
    EXPECT_EQ(without.pitch, reference.pitch);
    EXPECT_EQ(without.thrust, reference.thrust);
    // and the terms matter here
    EXPECT_GT(std::fabs(with.pitch - without.pitch), 1e-3);
    EXPECT_GT(std::fabs(with.thrust - without.thrust), 1e-3);
}

TEST(Eqs39To41, FreeFunctionsMatchThePrintedEquations) {
    const BodyRateTerms b{0.2, -0.1, 0.3, 1.5, -0.4, 0.6};  // p, q, r, u, v, w
    bool limited = false;
    const double a_x = 1.1, a_y = -0.9, a_z = 0.5;
    const double pitch = desired_pitch(b, a_x, g, 35 * deg, limited);
    EXPECT_DOUBLE_EQ(std::sin(pitch), (b.q * b.w - b.r * b.v + a_x) / g);
    const double roll = desired_roll(b, a_y, pitch, g, 35 * deg, limited);
    EXPECT_DOUBLE_EQ(std::sin(roll), (b.p * b.w - b.r * b.u - a_y) / (g * std::cos(pitch)));
    EXPECT_DOUBLE_EQ(desired_force(b, a_z, roll, pitch, m, g),
                     m * (b.p * b.v - b.q * b.u + g * std::cos(roll) * std::cos(pitch) + a_z));
    EXPECT_FALSE(limited);
}

// ---- set-point inputs ---------------------------------------------------------------------

TEST(SetPointInputs, EveryCombinationOfPositionVelocityAndAcceleration) {
    VehicleEstimate est;
    est.position[0] = 0.3, est.position[1] = -0.1, est.position[2] = 1.1;
    est.velocity[0] = 0.2, est.velocity[1] = 0.1, est.velocity[2] = -0.05;
    est.yaw = 0.4;
    for (int mask = 0; mask < 8; ++mask) {
        PositionReference ref;
        ref.yaw = 0.4;
        if (mask & 1) ref.position[0] = 0.5, ref.position[1] = 0.4, ref.position[2] = 1.5;
        if (mask & 2) ref.velocity[0] = -0.3, ref.velocity[1] = 0.6, ref.velocity[2] = 0.2;
        if (mask & 4)
            ref.acceleration[0] = 0.4, ref.acceleration[1] = -0.2, ref.acceleration[2] = 0.7;
        PositionController c = make(outer_params());
        const AttitudeThrustCommand cmd = c.update(est, ref, 0.01);
        ASSERT_EQ(cmd.status, StepStatus::ok) << mask;
        ASSERT_FALSE(cmd.tilt_limited) << mask;
        const V3 a = flc_command(est, ref);
        expect_near(axis_commands(cmd), a, 1e-14);
        expect_near(body_acceleration(cmd, est, m), a, 1e-12);
        // the feed-forward is r'' in the yaw frame
        const V3 ff = world_to_yaw_frame(v3(ref.acceleration), est.yaw);
        for (int i = 0; i < 3; ++i) EXPECT_NEAR(cmd.axis[i].feedforward, (&ff.x)[i], 1e-15);
    }
}

TEST(SetPointInputs, AccelerationFeedForwardAloneIsFlownExactly) {
    // at the set-point, the command is the feed-forward: the attitude and thrust fly r''
    PositionController c = make(outer_params());
    PositionReference ref;
    ref.acceleration[0] = 1.0, ref.acceleration[1] = 2.0, ref.acceleration[2] = -1.0;
    const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
    expect_near(body_acceleration(cmd, {}, m), v3(ref.acceleration), 1e-12);
}

// Each field of a reference set to NaN, +-Inf or beyond input_max is refused as a whole: the
// struct has no "unset" field (unlike PX4's NaN set-points), so nothing is partly used.
TEST(SetPointInputs, NaNInfAndHugeReferencesAreRejected) {
    const PositionControllerParams p = outer_params(true, 35 * deg, 0.1 * m * g, 1.95 * m * g);
    for (double bad : {nan_v, inf_v, -inf_v, 2 * input_max}) {
        for (int field = 0; field < 10; ++field) {
            PositionController c = make(p);
            PositionReference good;
            good.position[0] = 0.5;
            const AttitudeThrustCommand first = c.update({}, good, 0.01);
            PositionReference ref = good;
            double* fields[10] = {&ref.position[0],     &ref.position[1],     &ref.position[2],
                                  &ref.velocity[0],     &ref.velocity[1],     &ref.velocity[2],
                                  &ref.acceleration[0], &ref.acceleration[1], &ref.acceleration[2],
                                  &ref.yaw};
            *fields[field] = bad;
            const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
            EXPECT_EQ(cmd.status, StepStatus::rejected_reference) << field;
            EXPECT_EQ(cmd.roll, first.roll);
            EXPECT_EQ(cmd.pitch, first.pitch);
            EXPECT_EQ(cmd.thrust, first.thrust);
            EXPECT_EQ(c.rejected(), 1u);
            for (int i = 0; i < 3; ++i) EXPECT_EQ(c.axis(i).counters().steps, 1u);
            expect_inside_limits(cmd, p);
        }
    }
}

// ---- the total tilt limit -----------------------------------------------------------------

// PX4's limitTilt keeps the direction of the horizontal thrust and clips its angle to the
// vertical. Eqs. 39-40 turn the horizontal command a_h into the attitude whose gravity, seen in
// the body axes, supplies a_h (tilt asin(|a_h| / g)); limited, the command flies
// a_h g sin(tilt_max) / |a_h|: the same direction in the body axes, the magnitude clipped.
TEST(TiltLimit, DirectionKeptMagnitudeClipped) {
    const double tilt_max = 35 * deg;
    const double bound = g * std::sin(tilt_max);
    for (double angle = -M_PI; angle < M_PI; angle += M_PI / 8) {
        for (double size : {0.5, 0.99, 1.01, 3.0, 1e4}) {
            PositionController c = make(outer_params(false, tilt_max));
            PositionReference ref;
            // FLC position error (e_x, e_y) gives a = (gx.k1 e_x, gy.k1 e_y)
            ref.position[0] = size * bound * std::cos(angle) / gx.k1;
            ref.position[1] = size * bound * std::sin(angle) / gy.k1;
            ref.position[2] = 0.3;
            const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
            ASSERT_EQ(cmd.status, StepStatus::ok);
            const V3 a = axis_commands(cmd);
            const double a_h = std::hypot(a.x, a.y);
            const bool over = a_h > bound;
            EXPECT_EQ(cmd.tilt_limited, over) << size << " " << angle;
            EXPECT_EQ(cmd.tilt_limited, size > 1.0);
            const double scale = over ? bound / a_h : 1.0;
            const V3 flown = body_acceleration(cmd, {}, m);
            EXPECT_NEAR(flown.x, scale * a.x, 1e-9 * (1 + a_h));
            EXPECT_NEAR(flown.y, scale * a.y, 1e-9 * (1 + a_h));
            EXPECT_NEAR(flown.z, a.z, 1e-9);  // the z command is not given up for the tilt
            if (over) {
                EXPECT_NEAR(total_tilt(cmd), tilt_max, 1e-12);
            } else {
                EXPECT_LT(total_tilt(cmd), tilt_max);
            }
        }
    }
}

TEST(TiltLimit, EachAngleAloneWithinTiltIsNotEnough) {
    // roll and pitch of 30 deg each are a total tilt of 40.9 deg: PX4 limits the total
    PositionController c = make(outer_params(false, 35 * deg));
    PositionReference ref;
    ref.position[0] = g * std::sin(30 * deg) / gx.k1;
    ref.position[1] = -g * std::sin(30 * deg) / gy.k1;
    const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
    EXPECT_TRUE(cmd.tilt_limited);
    EXPECT_NEAR(total_tilt(cmd), 35 * deg, 1e-12);
    EXPECT_NEAR(std::fabs(cmd.pitch), std::asin(std::sin(35 * deg) / std::sqrt(2.0)), 1e-12);
}

TEST(TiltLimit, WithBodyRateTermsTheLimitedVectorIncludesThem) {
    // The limit applies to the whole horizontal argument of eqs. 39-40, the specific force
    // s = a_h + (omega x v_b)_h that the attitude must supply, so rotation-induced terms cannot
    // tilt the vehicle past tilt_max either; s keeps its direction and the vehicle flies
    // scale s - (omega x v_b)_h horizontally and a_z vertically (eq. 41 keeps its own terms).
    const double tilt_max = 20 * deg, bound = g * std::sin(tilt_max);
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    int limited = 0, free = 0;
    for (int k = 0; k < 2000; ++k) {
        VehicleEstimate est;
        PositionReference ref;
        for (int i = 0; i < 3; ++i) {
            est.velocity[i] = 3 * u(rng), est.rates[i] = 1.5 * u(rng);
            ref.position[i] = 2 * u(rng);
        }
        est.roll = 0.3 * u(rng), est.pitch = 0.3 * u(rng), est.yaw = M_PI * u(rng);
        ref.yaw = est.yaw;
        PositionController c = make(outer_params(true, tilt_max));
        const AttitudeThrustCommand cmd = c.update(est, ref, 0.01);
        ASSERT_EQ(cmd.status, StepStatus::ok);
        const V3 a = flc_command(est, ref);
        expect_near(axis_commands(cmd), a, 1e-13);
        const V3 v_b = attitude(est.roll, est.pitch, est.yaw).transposed() * v3(est.velocity);
        const V3 w = cross(v3(est.rates), v_b);
        const V3 s_h{a.x + w.x, a.y + w.y, 0};
        const double size = std::hypot(s_h.x, s_h.y);
        if (std::fabs(size - bound) < 1e-9) continue;  // too close to call
        EXPECT_EQ(cmd.tilt_limited, size > bound) << k;
        const double scale = size > bound ? bound / size : 1.0;
        const V3 flown = body_acceleration(cmd, est, m, true);
        EXPECT_NEAR(flown.x + w.x, scale * s_h.x, 1e-12);
        EXPECT_NEAR(flown.y + w.y, scale * s_h.y, 1e-12);
        if (!cmd.thrust_limited) {
            EXPECT_NEAR(flown.z, a.z, 1e-12);
        }
        if (cmd.tilt_limited) {
            EXPECT_NEAR(total_tilt(cmd), tilt_max, 1e-12);
            ++limited;
        } else {
            EXPECT_LT(total_tilt(cmd), tilt_max);
            ++free;
        }
    }
    EXPECT_GT(limited, 100);
    EXPECT_GT(free, 100);
}

TEST(TiltLimit, LimitTotalTiltAlone) {
    BodyRateTerms terms;  // zero
    double a_x = 8.0, a_y = -6.0;  // |a_h| = 10
    EXPECT_TRUE(limit_total_tilt(terms, a_x, a_y, g, 30 * deg));
    EXPECT_NEAR(std::hypot(a_x, a_y), g * 0.5, 1e-12);
    EXPECT_NEAR(a_x / a_y, 8.0 / -6.0, 1e-12);
    double b_x = 1.0, b_y = 2.0;
    EXPECT_FALSE(limit_total_tilt(terms, b_x, b_y, g, 30 * deg));
    EXPECT_EQ(b_x, 1.0);
    EXPECT_EQ(b_y, 2.0);
}

// ---- thrust limits ------------------------------------------------------------------------

TEST(ThrustLimit, MaxMinAndTheirFlags) {
    const double lo = 0.1 * m * g, hi = 1.95 * m * g;
    // z error e gives a_z = gz.k1 e, F = m (g + a_z) when level
    for (double a_z : {-50.0, -9.0, -8.0, 0.0, 5.0, 9.0, 10.0, 50.0}) {
        PositionController c = make(outer_params(false, 35 * deg, lo, hi));
        PositionReference ref;
        ref.position[2] = a_z / gz.k1;
        const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
        ASSERT_EQ(cmd.status, StepStatus::ok);
        const double force = m * (g + cmd.axis[2].command);
        const double want = force < lo ? lo : (force > hi ? hi : force);
        EXPECT_DOUBLE_EQ(cmd.thrust, want) << a_z;
        EXPECT_EQ(cmd.thrust_limited, force < lo || force > hi) << a_z;
        EXPECT_FALSE(cmd.tilt_limited);
    }
}

TEST(ThrustLimit, AtTheLimitExactlyIsNotLimited) {
    const double a_z = 2.0;
    const double hi = m * (g + a_z);  // exactly eq. 41 when level
    PositionController c = make(outer_params(false, 35 * deg, unset, hi));
    PositionReference ref;
    ref.position[2] = a_z / gz.k1;
    const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
    ASSERT_EQ(cmd.axis[2].command, a_z);
    EXPECT_EQ(cmd.thrust, hi);
    EXPECT_FALSE(cmd.thrust_limited);
}

TEST(ThrustLimit, UnsetMinIsZeroUnsetMaxIsNoBound) {
    PositionController c = make(outer_params());  // both unset
    PositionReference down;
    down.position[2] = -100.0;
    const AttitudeThrustCommand fall = c.update({}, down, 0.01);
    EXPECT_EQ(fall.thrust, 0.0);  // never a negative thrust
    EXPECT_TRUE(fall.thrust_limited);
    PositionController d = make(outer_params());
    PositionReference up;
    up.position[2] = 100.0;
    const AttitudeThrustCommand climb = d.update({}, up, 0.01);
    EXPECT_DOUBLE_EQ(climb.thrust, m * (g + gz.k1 * 100.0));
    EXPECT_FALSE(climb.thrust_limited);
}

TEST(ThrustLimit, HeldThrustBeforeTheFirstStepIsInsideTheLimits) {
    for (auto [lo, hi] : {std::pair{unset, unset}, std::pair{0.1 * m * g, 1.95 * m * g},
                          std::pair{2 * m * g, 3 * m * g}, std::pair{unset, 0.5 * m * g}}) {
        const PositionControllerParams p = outer_params(false, 35 * deg, lo, hi);
        PositionController c = make(p);
        const AttitudeThrustCommand held = c.update({}, {}, nan_v);
        EXPECT_EQ(held.status, StepStatus::rejected_dt);
        const double want = clamp_to(m * g, is_set(lo) ? lo : 0.0, hi);
        EXPECT_EQ(held.thrust, want);
        EXPECT_EQ(held.roll, 0.0);
        EXPECT_EQ(held.pitch, 0.0);
        expect_inside_limits(held, p);
    }
}

// ---- both limits ----------------------------------------------------------------------------

TEST(TiltAndThrustLimits, TogetherEachFlagged) {
    const double lo = 0.1 * m * g, hi = 1.95 * m * g, tilt_max = 35 * deg;
    struct Case {
        double ex, ey, ez;
        bool tilt, thrust;
    };
    for (const Case k : {Case{0.1, 0.1, 0.1, false, false}, Case{20, -20, 0.1, true, false},
                         Case{0.1, 0.1, 20, false, true}, Case{20, -20, 20, true, true},
                         Case{-20, 5, -20, true, true}, Case{0.1, 0.1, -20, false, true}}) {
        PositionController c = make(outer_params(false, tilt_max, lo, hi));
        PositionReference ref;
        ref.position[0] = k.ex, ref.position[1] = k.ey, ref.position[2] = k.ez;
        const AttitudeThrustCommand cmd = c.update({}, ref, 0.01);
        ASSERT_EQ(cmd.status, StepStatus::ok);
        EXPECT_EQ(cmd.tilt_limited, k.tilt) << k.ex << " " << k.ey << " " << k.ez;
        EXPECT_EQ(cmd.thrust_limited, k.thrust) << k.ex << " " << k.ey << " " << k.ez;
        expect_inside_limits(cmd, outer_params(false, tilt_max, lo, hi));
        // eq. 41 with the limited angles: cos(phi) cos(theta) is cos(total tilt)
        const double force = m * (g * std::cos(total_tilt(cmd)) + cmd.axis[2].command);
        EXPECT_NEAR(cmd.thrust, clamp_to(force, lo, hi), 1e-9);
        if (k.tilt) {
            EXPECT_NEAR(total_tilt(cmd), tilt_max, 1e-12);
        }
    }
}

// ---- invalid estimates and dt ---------------------------------------------------------------

TEST(InvalidEstimates, NaNInfAndHugeAreRejectedAndTheCommandHeld) {
    const PositionControllerParams p = outer_params(true, 35 * deg, 0.1 * m * g, 1.95 * m * g);
    for (double bad : {nan_v, inf_v, -inf_v, 1.5 * input_max, -1e300}) {
        for (int field = 0; field < 12; ++field) {
            PositionController c = make(p);
            PositionReference ref;
            ref.position[0] = 0.7, ref.position[2] = 0.2;
            const AttitudeThrustCommand first = c.update({}, ref, 0.01);
            VehicleEstimate est;
            double* fields[12] = {&est.position[0], &est.position[1], &est.position[2],
                                  &est.velocity[0], &est.velocity[1], &est.velocity[2],
                                  &est.rates[0],    &est.rates[1],    &est.rates[2],
                                  &est.roll,        &est.pitch,       &est.yaw};
            *fields[field] = bad;
            const AttitudeThrustCommand cmd = c.update(est, ref, 0.01);
            EXPECT_EQ(cmd.status, StepStatus::rejected_measurement) << field << " " << bad;
            EXPECT_EQ(cmd.roll, first.roll);
            EXPECT_EQ(cmd.pitch, first.pitch);
            EXPECT_EQ(cmd.yaw, first.yaw);
            EXPECT_EQ(cmd.thrust, first.thrust);
            EXPECT_EQ(cmd.tilt_limited, first.tilt_limited);
            EXPECT_EQ(cmd.thrust_limited, first.thrust_limited);
            EXPECT_EQ(c.rejected(), 1u);
            expect_inside_limits(cmd, p);
        }
    }
}

TEST(InvalidEstimates, BadDtIsRejected) {
    for (double dt : {nan_v, inf_v, -0.01, 0.0, 1e-310, dt_min / 2, 1.5 * dt_max}) {
        PositionController c = make(outer_params());
        EXPECT_EQ(c.update({}, {}, dt).status, StepStatus::rejected_dt) << dt;
        EXPECT_EQ(c.rejected(), 1u);
    }
    PositionController c = make(outer_params());
    EXPECT_EQ(c.update({}, {}, dt_min).status, StepStatus::ok);
    EXPECT_EQ(c.update({}, {}, dt_max).status, StepStatus::ok);
}

TEST(InvalidEstimates, RejectedStepsLeaveTheLearningStateUntouched) {
    // SL-FLC learns every step: a controller that saw rejected inputs in between must command
    // exactly what one that never saw them commands
    SlflcParams s;
    s.k1_des = 4.5, s.k2_des = 4.0, s.k1_initial = 4.3, s.k2_initial = 3.8;
    s.alpha1 = s.alpha2 = 0.02, s.alpha_d = 0.2;
    const PositionControllerParams p = outer_params(true, 35 * deg, 0.1 * m * g, 1.95 * m * g);
    PositionController clean, noisy;
    ASSERT_TRUE(clean.configure(p, s, s, s).ok);
    ASSERT_TRUE(noisy.configure(p, s, s, s).ok);
    VehicleEstimate bad;
    bad.velocity[1] = nan_v;
    PositionReference bad_ref;
    bad_ref.acceleration[2] = inf_v;
    for (int k = 0; k < 200; ++k) {
        VehicleEstimate est;
        est.position[0] = 0.01 * k, est.velocity[0] = 0.1, est.position[2] = 1.0;
        est.rates[2] = 0.05, est.yaw = 0.001 * k;
        PositionReference ref;
        ref.position[0] = 0.5, ref.position[2] = 1.5, ref.yaw = 0.001 * k;
        if (k % 3 == 0) noisy.update(bad, ref, 0.01);
        if (k % 5 == 0) noisy.update(est, bad_ref, 0.01);
        if (k % 7 == 0) noisy.update(est, ref, -1.0);
        const AttitudeThrustCommand a = clean.update(est, ref, 0.01);
        const AttitudeThrustCommand b = noisy.update(est, ref, 0.01);
        ASSERT_EQ(a.status, StepStatus::ok);
        ASSERT_EQ(b.status, StepStatus::ok);
        EXPECT_EQ(a.roll, b.roll);
        EXPECT_EQ(a.pitch, b.pitch);
        EXPECT_EQ(a.thrust, b.thrust);
        for (int i = 0; i < 3; ++i) {
            EXPECT_EQ(clean.axis(i).k1(), noisy.axis(i).k1());
            EXPECT_EQ(clean.axis(i).disturbance_estimate(), noisy.axis(i).disturbance_estimate());
        }
    }
    EXPECT_EQ(clean.rejected(), 0u);
    EXPECT_EQ(noisy.rejected(), 67u + 40u + 29u);
}

TEST(InvalidEstimates, HugeButValidInputsStayFiniteAndInsideTheLimits) {
    // log-uniform magnitudes up to input_max in every field, both law families
    std::mt19937_64 rng(20240610);
    std::uniform_real_distribution<double> exponent(-3.0, 6.0), sign(-1.0, 1.0);
    const auto draw = [&] { return (sign(rng) < 0 ? -1.0 : 1.0) * std::pow(10.0, exponent(rng)); };
    const PositionControllerParams p = outer_params(true, 35 * deg, 0.1 * m * g, 1.95 * m * g);
    SlflcParams s;
    s.alpha1 = s.alpha2 = 0.5, s.alpha_d = 1.0, s.allow_unstable = true;
    PositionController flc_loop = make(p), sl_loop;
    ASSERT_TRUE(sl_loop.configure(p, s, s, s).ok);
    int ok = 0;
    for (int k = 0; k < 20000; ++k) {
        VehicleEstimate est;
        PositionReference ref;
        for (int i = 0; i < 3; ++i) {
            est.position[i] = draw(), est.velocity[i] = draw(), est.rates[i] = draw();
            ref.position[i] = draw(), ref.velocity[i] = draw(), ref.acceleration[i] = draw();
        }
        est.roll = draw(), est.pitch = draw(), est.yaw = draw(), ref.yaw = draw();
        for (PositionController* c : {&flc_loop, &sl_loop}) {
            const AttitudeThrustCommand cmd = c->update(est, ref, 0.01);
            expect_inside_limits(cmd, p);
            ok += cmd.status == StepStatus::ok;
        }
        if (::testing::Test::HasFailure()) return;
    }
    EXPECT_GT(ok, 1000);  // most are flown, not just rejected
}

// ---- yaw ----------------------------------------------------------------------------------

TEST(Yaw, TheReferenceYawIsPassedThroughTheVehiclesYawSetsTheFrame) {
    VehicleEstimate est;
    est.yaw = 1.0;
    for (double ref_yaw : {0.0, -0.5, 2.0, 3 * M_PI}) {
        PositionController c = make(outer_params());
        PositionReference ref;
        ref.yaw = ref_yaw;
        ref.position[0] = 1.0;
        const AttitudeThrustCommand cmd = c.update(est, ref, 0.01);
        EXPECT_EQ(cmd.yaw, ref_yaw);  // not wrapped, not rate-limited
        // the axes work in the frame of the vehicle's yaw, whatever the reference's
        expect_near(axis_commands(cmd), flc_command(est, ref), 1e-14);
        EXPECT_NEAR(cmd.axis[0].command, gx.k1 * std::cos(1.0), 1e-14);
        EXPECT_NEAR(cmd.axis[1].command, -gy.k1 * std::sin(1.0), 1e-14);
    }
}

TEST(Yaw, ATurnedVehicleFliesTheSameWorldManoeuvre) {
    // Equal x and y gains: an error along the heading is flown exactly as by a vehicle at yaw 0,
    // rotated; an error across it differs only by the second-order twist of eqs. 39-40.
    for (double yaw : {0.3, 1.2, -2.0}) {
        const PositionControllerParams p = outer_params();
        PositionController turned, level;
        ASSERT_TRUE(turned.configure(p, flc(gx), flc(gx), flc(gz)).ok);
        ASSERT_TRUE(level.configure(p, flc(gx), flc(gx), flc(gz)).ok);
        VehicleEstimate est;
        est.yaw = yaw;
        PositionReference along;
        along.yaw = yaw;
        along.position[0] = 0.6 * std::cos(yaw), along.position[1] = 0.6 * std::sin(yaw);
        PositionReference ahead;
        ahead.position[0] = 0.6;
        const AttitudeThrustCommand a = turned.update(est, along, 0.01);
        const AttitudeThrustCommand b = level.update({}, ahead, 0.01);
        expect_near(world_acceleration(a, yaw, m), rot_z(yaw) * world_acceleration(b, 0.0, m),
                    1e-12);

        PositionController turned2, level2;
        ASSERT_TRUE(turned2.configure(p, flc(gx), flc(gx), flc(gz)).ok);
        ASSERT_TRUE(level2.configure(p, flc(gx), flc(gx), flc(gz)).ok);
        PositionReference world_x = ahead;
        world_x.yaw = yaw;
        const AttitudeThrustCommand c = turned2.update(est, world_x, 0.01);
        const AttitudeThrustCommand d = level2.update({}, ahead, 0.01);
        expect_near(world_acceleration(c, yaw, m), world_acceleration(d, 0.0, m), 2e-3);
    }
}

// ---- reset ----------------------------------------------------------------------------------

TEST(Reset, ForgetsTheLastCommandAndTheCount) {
    PositionController c = make(outer_params(false, 35 * deg, unset, 1.5 * m * g));
    PositionReference ref;
    ref.position[0] = 50.0, ref.position[2] = 50.0;
    c.update({}, ref, 0.01);
    c.update({}, {}, nan_v);
    EXPECT_EQ(c.rejected(), 1u);
    c.reset();
    EXPECT_EQ(c.rejected(), 0u);
    const AttitudeThrustCommand held = c.update({}, {}, nan_v);
    EXPECT_EQ(held.roll, 0.0);
    EXPECT_EQ(held.pitch, 0.0);
    EXPECT_EQ(held.thrust, m * g);
    EXPECT_FALSE(held.tilt_limited);
    EXPECT_FALSE(held.thrust_limited);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(c.axis(i).counters().steps, 0u);
}

// ---- the quaternion of the command --------------------------------------------------------

TEST(QuaternionFromEuler, MatchesTheRotationMatrix) {
    for (double roll = -M_PI; roll <= M_PI; roll += 0.35)
        for (double pitch = -M_PI / 2; pitch <= M_PI / 2; pitch += 0.3)
            for (double yaw = -M_PI; yaw <= M_PI; yaw += 0.45) {
                const Quaternion q = quaternion_from_euler(roll, pitch, yaw);
                EXPECT_NEAR(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z, 1.0, 1e-15);
                expect_same_matrix(matrix_of(q), attitude(roll, pitch, yaw), 1e-15);
            }
}

TEST(QuaternionFromEuler, ElementaryRotations) {
    const double t = 0.8;
    const auto expect_q = [](Quaternion q, double w, double x, double y, double z) {
        EXPECT_NEAR(q.w, w, 1e-16);
        EXPECT_NEAR(q.x, x, 1e-16);
        EXPECT_NEAR(q.y, y, 1e-16);
        EXPECT_NEAR(q.z, z, 1e-16);
    };
    expect_q(quaternion_from_euler(0, 0, 0), 1, 0, 0, 0);
    expect_q(quaternion_from_euler(t, 0, 0), std::cos(t / 2), std::sin(t / 2), 0, 0);
    expect_q(quaternion_from_euler(0, t, 0), std::cos(t / 2), 0, std::sin(t / 2), 0);
    expect_q(quaternion_from_euler(0, 0, t), std::cos(t / 2), 0, 0, std::sin(t / 2));
}

TEST(QuaternionFromEuler, OfTheCommandRotatesBodyZOntoTheThrustAxis) {
    PositionController c = make(outer_params());
    VehicleEstimate est;
    est.yaw = 0.9;
    PositionReference ref;
    ref.position[0] = 0.8, ref.position[1] = -0.5, ref.yaw = 0.9;
    const AttitudeThrustCommand cmd = c.update(est, ref, 0.01);
    const Quaternion q = quaternion_from_euler(cmd.roll, cmd.pitch, cmd.yaw);
    // v' = q v q*, written out for v = e_z
    const V3 u{q.x, q.y, q.z};
    const V3 ez{0, 0, 1};
    const V3 t = 2.0 * cross(u, ez);
    const V3 rotated = ez + q.w * t + cross(u, t);
    expect_near(rotated, attitude(cmd.roll, cmd.pitch, cmd.yaw) * ez, 1e-15);
}

// A learnt gain that leaves (0, inf) is reported (latched until reset): eq. 17 with e1 = 1 m
// and a 10 m/s velocity jump moves k1 by dt alpha1 c e1, c = e2' + k2_des e2 + k1_des e1 of
// eq. 12 = -1000 - 40 + 4.5, i.e. by -10.355 for alpha1 = 1: from 4.3 through zero.
TEST(LawHealth, AGainThatLeavesItsDomainIsReportedUntilReset) {
    SlflcParams a;
    a.k1_des = 4.5, a.k2_des = 4.0, a.k1_initial = 4.3, a.k2_initial = 3.8;
    a.alpha1 = 1.0, a.alpha2 = 0.0, a.alpha_d = 0.0;
    PositionController pc;
    ASSERT_TRUE(pc.configure(PositionControllerParams{}, a, a, a));
    VehicleEstimate est;
    PositionReference ref;
    est.position[0] = -1.0;
    pc.update(est, ref, 0.01);
    EXPECT_TRUE(pc.health());  // the first step learns nothing
    est.velocity[0] = 10.0;
    pc.update(est, ref, 0.01);
    ASSERT_FALSE(pc.health());
    EXPECT_EQ(pc.health().fault, LawFault::gain_not_positive);
    EXPECT_EQ(pc.health().axis, 0);
    EXPECT_EQ(pc.health().gain, 1);
    EXPECT_NEAR(pc.health().value, 4.3 + 0.01 * (-1000.0 - 40.0 + 4.5), 1e-9);
    EXPECT_NEAR(pc.health().value, pc.axis(0).k1(), 0.0);
    est.velocity[0] = 0.0;
    est.position[0] = 0.0;
    pc.update(est, ref, 0.01);
    EXPECT_EQ(pc.health().fault, LawFault::gain_not_positive);
    pc.reset();
    EXPECT_TRUE(pc.health());
}


// An overflow in one axis, driven through the outer loop: the step is rejected and every axis
// restored (none half-updated), the last command held, the fault reported (latched until
// reset), and the next ordinary step flies again from the restored state. With the largest
// gains and learning rates configure() accepts, c ~ k_des e ~ 1e10 and k' = alpha c e ~ 1e19
// per second on z: beyond state_max (as Overflow.AStepThatWouldOverflowIsRolledBack, one axis).
TEST(LawHealth, AnOverflowThroughTheOuterLoopIsRolledBackAndReportedUntilReset) {
    SlflcParams xy;
    xy.k1_des = 4.5, xy.k2_des = 4.0, xy.k1_initial = 4.3, xy.k2_initial = 3.8;
    xy.alpha1 = xy.alpha2 = 0.02, xy.alpha_d = 0.2;
    SlflcParams z;
    z.k1_des = z.k2_des = z.k1_initial = z.k2_initial = gain_max;
    z.alpha1 = z.alpha2 = z.alpha_d = learning_rate_max;
    z.allow_unstable = true;
    z.limits.command_min = -50, z.limits.command_max = 50;
    PositionController pc;
    ASSERT_TRUE(pc.configure(outer_params(true, 35 * deg, 0.1 * m * g, 1.95 * m * g), xy, xy, z));
    VehicleEstimate est;
    est.position[0] = 0.3;  // x learns on every step that stands
    PositionReference ref;
    ASSERT_EQ(pc.update(est, ref, 0.01).status, StepStatus::ok);  // the first step learns nothing
    est.velocity[0] = 0.5;
    const AttitudeThrustCommand first = pc.update(est, ref, 0.01);
    ASSERT_EQ(first.status, StepStatus::ok);
    const double k1_x = pc.axis(0).k1(), d_x = pc.axis(0).disturbance_estimate();
    ASSERT_NE(k1_x, xy.k1_initial);  // x has learnt, so a half-updated x would show
    const double k1_z = pc.axis(2).k1();

    VehicleEstimate far = est;
    far.position[2] = -input_max, far.velocity[2] = input_max;
    const AttitudeThrustCommand cmd = pc.update(far, ref, dt_max);
    EXPECT_EQ(cmd.status, StepStatus::rejected_overflow);
    EXPECT_EQ(cmd.roll, first.roll);
    EXPECT_EQ(cmd.pitch, first.pitch);
    EXPECT_EQ(cmd.thrust, first.thrust);
    EXPECT_EQ(pc.rejected(), 1u);
    // x stepped before z overflowed and was restored with it
    EXPECT_EQ(pc.axis(0).k1(), k1_x);
    EXPECT_EQ(pc.axis(0).disturbance_estimate(), d_x);
    EXPECT_EQ(pc.axis(2).k1(), k1_z);
    ASSERT_FALSE(pc.health());
    EXPECT_EQ(pc.health().fault, LawFault::state_out_of_range);
    EXPECT_EQ(pc.health().axis, 2);

    // an ordinary step stands again, and the fault stays reported until reset()
    const AttitudeThrustCommand next = pc.update(est, ref, 0.01);
    EXPECT_EQ(next.status, StepStatus::ok);
    EXPECT_TRUE(std::isfinite(next.roll) && std::isfinite(next.pitch) && std::isfinite(next.thrust));
    EXPECT_EQ(pc.health().fault, LawFault::state_out_of_range);
    pc.reset();
    EXPECT_TRUE(pc.health());
}

}  // namespace
