// One declaration per parameter. A parameter struct is written as a list
//
//     #define SLFLC_FOO_PARAMETERS(P)
//         P(double, name, lo, hi, bounds, "unit", "description", default...)
//
// from which SLFLC_PARAMETER_STRUCT makes the struct (its fields and defaults), the table of
// ParameterInfo (name, kind, range, unit, description) and a visitor. Everything else is derived
// from those: check_parameters() (the range check of every field, whose message names the scenario
// key), the Python bindings (one def_rw per field) and the scenario schema with its defaults.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>

#include "slflc/axis.hpp"

namespace slflc {

enum class ParameterKind : std::uint8_t { real, vector, flag, integer };

// Which ends of [lo, hi] are allowed; the *_or_unset kinds also allow NaN ("unset", the
// declared default of such a parameter).
enum class Bounds : std::uint8_t { closed, open_below, open_above, open, closed_or_unset, open_below_or_unset };

inline bool open_below(Bounds b) noexcept {
    return b == Bounds::open_below || b == Bounds::open || b == Bounds::open_below_or_unset;
}
inline bool open_above(Bounds b) noexcept { return b == Bounds::open_above || b == Bounds::open; }
inline bool may_be_unset(Bounds b) noexcept {
    return b == Bounds::closed_or_unset || b == Bounds::open_below_or_unset;
}

struct ParameterInfo {
    const char* name;  // the field and the scenario key
    ParameterKind kind;
    double lo, hi;
    Bounds bounds;
    const char* unit;
    const char* description;
    bool required;  // declared without a default: a scenario must give it
};

template <class T>
struct parameter_kind_of;
template <>
struct parameter_kind_of<double> {
    static constexpr ParameterKind value = ParameterKind::real;
};
template <>
struct parameter_kind_of<int> {
    static constexpr ParameterKind value = ParameterKind::integer;
};
template <>
struct parameter_kind_of<bool> {
    static constexpr ParameterKind value = ParameterKind::flag;
};

inline bool in_range(const ParameterInfo& p, double v) noexcept {
    if (std::isnan(v) && may_be_unset(p.bounds)) return true;
    if (!std::isfinite(v)) return false;
    if (open_below(p.bounds) ? !(v > p.lo) : !(v >= p.lo)) return false;
    return open_above(p.bounds) ? v < p.hi : v <= p.hi;
}

inline ConfigCheck range_error(const char* section, const ParameterInfo& p, double v) noexcept {
    ConfigCheck c;
    c.ok = false;
    std::snprintf(c.field, sizeof(c.field), "%s%s%s", section, *section ? "." : "", p.name);
    std::snprintf(c.message, sizeof(c.message), "%s: must be in %c%g, %g%c%s (got %g)", c.field,
                  open_below(p.bounds) ? '(' : '[', p.lo, p.hi, open_above(p.bounds) ? ')' : ']',
                  may_be_unset(p.bounds) ? " or unset" : "", v);
    return c;
}

inline ConfigCheck check_value(const char* section, const ParameterInfo& p, double v) noexcept {
    if (!in_range(p, v)) return range_error(section, p, v);
    return {};
}


inline ConfigCheck check_value(const char* section, const ParameterInfo& p, int v) noexcept {
    return check_value(section, p, static_cast<double>(v));
}

inline ConfigCheck check_value(const char*, const ParameterInfo&, bool) noexcept { return {}; }

// The declaration of a struct's parameters: the type that SLFLC_DECLARE_PARAMETERS makes for it,
// found by argument-dependent lookup of parameters_of() in the struct's own namespace.
template <class T>
using Parameters = decltype(parameters_of(static_cast<const T*>(nullptr)));

// The declaration of T's parameter `name` (nullptr if T declares none of that name).
template <class T>
const ParameterInfo* declared(const char* name) noexcept {
    for (const ParameterInfo& info : Parameters<T>::info)
        if (std::strcmp(info.name, name) == 0) return &info;
    return nullptr;
}

// Every field of `params` against its declared range; the message names `section.key`.
template <class T>
ConfigCheck check_parameters(const T& params, const char* section = Parameters<T>::section) noexcept {
    ConfigCheck result;
    Parameters<T>::visit(params, [&](const ParameterInfo& info, const auto& value) {
        if (result.ok) result = check_value(section, info, value);
    });
    return result;
}

}  // namespace slflc

#define SLFLC_PARAMETER_FIELD(TYPE, NAME, LO, HI, BOUNDS, UNIT, DESCRIPTION, ...) \
    TYPE NAME{__VA_ARGS__};
#define SLFLC_PARAMETER_INFO(TYPE, NAME, LO, HI, BOUNDS, UNIT, DESCRIPTION, ...)             \
    ::slflc::ParameterInfo{#NAME, ::slflc::parameter_kind_of<TYPE>::value, LO, HI, \
                                ::slflc::Bounds::BOUNDS, UNIT, DESCRIPTION,             \
                                (#__VA_ARGS__)[0] == '\0'},
#define SLFLC_PARAMETER_MEMBER(TYPE, NAME, LO, HI, BOUNDS, UNIT, DESCRIPTION, ...) \
    f(info[index++], &Struct::NAME);

// A struct whose fields are all declared by LIST, and its declaration; SECTION is where its keys
// live in a scenario file ("vehicle", "disturbances.wind", ...; "" for none).
#define SLFLC_PARAMETER_STRUCT(STRUCT, SECTION, LIST) \
    struct STRUCT {                                   \
        LIST(SLFLC_PARAMETER_FIELD)                   \
    };                                                \
    SLFLC_DECLARE_PARAMETERS(STRUCT, SECTION, LIST)

// The declaration of a struct that holds the fields LIST declares (among others): a type with the
// table `info`, `each_member` and `visit`, and parameters_of() that names it. Use in the struct's
// namespace, after the struct.
#define SLFLC_DECLARE_PARAMETERS(STRUCT, SECTION, LIST)                                   \
    struct STRUCT##Declaration {                                                          \
        using Struct = STRUCT;                                                            \
        static constexpr const char* section = SECTION;                                   \
        static constexpr ::slflc::ParameterInfo info[] = {LIST(SLFLC_PARAMETER_INFO)};    \
        static constexpr int count = sizeof(info) / sizeof(info[0]);                      \
        /* f(info, &Struct::field) for every declared field, in order */                  \
        template <class F>                                                                \
        static void each_member(F&& f) {                                                  \
            int index = 0;                                                                \
            LIST(SLFLC_PARAMETER_MEMBER)                                                  \
            (void)index;                                                                  \
        }                                                                                 \
        template <class S, class F>                                                       \
        static void visit(S& params, F&& visitor) {                                       \
            each_member([&](const ::slflc::ParameterInfo& i, auto member) {               \
                visitor(i, params.*member);                                               \
            });                                                                           \
        }                                                                                 \
    };                                                                                    \
    inline STRUCT##Declaration parameters_of(const STRUCT*) noexcept { return {}; }
