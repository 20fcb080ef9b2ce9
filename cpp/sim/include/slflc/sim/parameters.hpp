// The simulator's parameter declarations: the core's machinery (slflc/parameters.hpp) with
// 3-vectors, whose every component is checked against the declared range.
#pragma once

#include "slflc/parameters.hpp"
#include "slflc/sim/vec.hpp"

namespace slflc {
template <>
struct parameter_kind_of<sim::Vec3> {
    static constexpr ParameterKind value = ParameterKind::vector;
};
}  // namespace slflc

namespace slflc::sim {

inline ConfigCheck check_value(const char* section, const ParameterInfo& p, const Vec3& v) noexcept {
    for (double c : {v.x, v.y, v.z})
        if (!in_range(p, c)) return range_error(section, p, c);
    return {};
}

}  // namespace slflc::sim
