// The attitude conversion of the core: Z-Y-X Euler angles to a unit quaternion, the project's
// one implementation (the simulator, the bindings and the MAVLink runtime all use it).
//
// R = Rz(yaw) Ry(pitch) Rx(roll) rotates body vectors into the world; the quaternion (w, x, y, z)
// is the same rotation (q and -q are the same rotation; the sign is the formula's).
#pragma once

#include <cmath>

namespace slflc {

struct Quaternion {
    double w = 1.0, x = 0.0, y = 0.0, z = 0.0;
};

inline Quaternion quaternion_from_euler(double roll, double pitch, double yaw) noexcept {
    const double cr = std::cos(roll / 2), sr = std::sin(roll / 2);
    const double cp = std::cos(pitch / 2), sp = std::sin(pitch / 2);
    const double cy = std::cos(yaw / 2), sy = std::sin(yaw / 2);
    return {cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy};
}

}  // namespace slflc
