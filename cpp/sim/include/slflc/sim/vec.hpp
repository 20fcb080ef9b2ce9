// Small fixed-size vector and rotation helpers for the rigid-body simulation.
#pragma once

#include <cmath>

#include "slflc/attitude.hpp"

namespace slflc::sim {

struct Vec3 {
    double x = 0.0, y = 0.0, z = 0.0;

    constexpr Vec3 operator+(const Vec3& o) const noexcept { return {x + o.x, y + o.y, z + o.z}; }
    constexpr Vec3 operator-(const Vec3& o) const noexcept { return {x - o.x, y - o.y, z - o.z}; }
    constexpr Vec3 operator*(double s) const noexcept { return {x * s, y * s, z * s}; }
    constexpr Vec3 operator-() const noexcept { return {-x, -y, -z}; }
    Vec3& operator+=(const Vec3& o) noexcept {
        x += o.x;
        y += o.y;
        z += o.z;
        return *this;
    }
    constexpr double operator[](int i) const noexcept { return i == 0 ? x : (i == 1 ? y : z); }
};

constexpr Vec3 operator*(double s, const Vec3& v) noexcept { return v * s; }
constexpr double dot(const Vec3& a, const Vec3& b) noexcept {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
constexpr Vec3 cross(const Vec3& a, const Vec3& b) noexcept {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double norm(const Vec3& v) noexcept { return std::sqrt(dot(v, v)); }
constexpr Vec3 hadamard(const Vec3& a, const Vec3& b) noexcept {
    return {a.x * b.x, a.y * b.y, a.z * b.z};
}

// Unit quaternion (w, x, y, z) rotating body vectors into the world frame: the core's.
using Quat = slflc::Quaternion;

constexpr Quat operator*(const Quat& a, const Quat& b) noexcept {
    return {a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
            a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
            a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
            a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w};
}
constexpr Quat conjugate(const Quat& q) noexcept { return {q.w, -q.x, -q.y, -q.z}; }

inline Quat normalized(const Quat& q) noexcept {
    const double n = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    return {q.w / n, q.x / n, q.y / n, q.z / n};
}

// body -> world
constexpr Vec3 rotate(const Quat& q, const Vec3& v) noexcept {
    const Vec3 u{q.x, q.y, q.z};
    const Vec3 t = 2.0 * cross(u, v);
    return v + q.w * t + cross(u, t);
}
// world -> body
constexpr Vec3 rotate_inverse(const Quat& q, const Vec3& v) noexcept {
    return rotate(conjugate(q), v);
}

// q' = q (x) (0, omega) / 2, omega in the body frame
constexpr Quat quaternion_rate(const Quat& q, const Vec3& omega) noexcept {
    const Quat r = q * Quat{0.0, omega.x, omega.y, omega.z};
    return {0.5 * r.w, 0.5 * r.x, 0.5 * r.y, 0.5 * r.z};
}

// Z-Y-X (yaw, pitch, roll) Euler angles of a quaternion, R = Rz(yaw) Ry(pitch) Rx(roll): the
// inverse of the core's slflc::quaternion_from_euler (slflc/attitude.hpp).
struct Euler {
    double roll = 0.0, pitch = 0.0, yaw = 0.0;
};

inline Euler to_euler(const Quat& q) noexcept {
    const double sinp = 2.0 * (q.w * q.y - q.z * q.x);
    return {std::atan2(2.0 * (q.w * q.x + q.y * q.z), 1.0 - 2.0 * (q.x * q.x + q.y * q.y)),
            std::asin(sinp > 1.0 ? 1.0 : (sinp < -1.0 ? -1.0 : sinp)),
            std::atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))};
}

}  // namespace slflc::sim
