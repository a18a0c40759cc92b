// The contact model families as compile-time lists: for every sub-model its name (the one spelling
// Python, the scene description and the test files use), its enum value (what the kernels switch on)
// and the PairSpec / AdhesionParams fields it reads. The bindings export these lists
// (_yadeext.model_registry()); yadeext/models.py builds every Python table from them, so a new
// sub-model is one enum value, its kernel and one entry here (docs/adding_a_contact_model.md).
//
// Damping models are host-side mappings e -> damping factor (restitution.hpp), so their entry also
// carries the mapping: make_pair_params (pair_table.hpp) looks the model up here.
//
// Host side only: nothing here is read in the time loop.
#pragma once
#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>

#include "adhesion.hpp"
#include "damping.hpp"
#include "restitution.hpp"
#include "rolling.hpp"
#include "tangential.hpp"

namespace yadeext::contact::registry {

// Fields of PairSpec (or of PairSpec::adhesion, AdhesionParams) one model reads besides restitution and
// the friction coefficients, which every pair has. Unused slots are empty.
constexpr std::size_t kMaxParameters = 4;
using Parameters = std::array<std::string_view, kMaxParameters>;

template <class Enum>
struct Entry {
    std::string_view name;
    Enum value;
    Parameters parameters;
    std::string_view summary;
};

using RollingEntry = Entry<RollingModel>;
using AdhesionEntry = Entry<AdhesionModel>;
using JkrBreakEntry = Entry<JkrBreak>;
using TangentialEntry = Entry<TangentialModel>;

struct DampingEntry {
    std::string_view name;
    DampingModel value;
    Parameters parameters;
    std::string_view summary;
    double (*factor)(double restitution);  // the damping factor c / sqrt(S m*) for a restitution in (0, 1]
    bool clips_attraction;                 // the total normal force is kept >= 0
    bool yade_style;                       // YADE's viscous cap under DMT tension and its tangential cap
};

#ifdef YADEEXT_TOY_MODEL
// Test-only sub-model (tests/python/test_registry.py builds a module with it): the linear mapping
// factor = 2 (1 - e), clipped like "exact". Proves that an entry here reaches every Python table.
inline double toy_linear_damping_factor(double e) { return 2.0 * (1.0 - e); }
constexpr DampingModel kToyDamping = static_cast<DampingModel>(3);
#endif

inline constexpr RollingEntry kRollingModels[] = {
    {"none", RollingModel::None, {}, "no rolling resistance"},
    {"A", RollingModel::ModelA, {"rolling_friction"}, "EDEM type A: constant directional torque mu_r F_n R"},
    {"C", RollingModel::ModelC, {"rolling_friction", "rolling_damping"},
     "EPSD (Ai et al. 2011): elastic-plastic spring with viscous damping below the limit"},
    {"yade", RollingModel::Yade, {"rolling_friction", "rolling_stiffness"},
     "YADE's Mindlin moment law: constant k_r, cap eta R_mean |F_n|"},
};

inline constexpr AdhesionEntry kAdhesionModels[] = {
    {"none", AdhesionModel::None, {}, "Hertz alone"},
    {"jkr", AdhesionModel::Jkr, {"work_of_adhesion", "break_control"}, "JKR on its stable branch, hysteretic"},
    {"dmt", AdhesionModel::Dmt, {"work_of_adhesion"}, "DMT as YADE's Mindlin law: F = F_hertz - 2 pi w R*"},
    {"constant", AdhesionModel::Constant, {"adhesive_distance", "force_fraction"},
     "Rocky constant adhesion: force_fraction x the reference weight while the gap is below d_a"},
    {"linear", AdhesionModel::Linear, {"adhesive_distance", "stiffness_fraction"},
     "Rocky linear adhesion: k_c (d_a - gap), k_c = stiffness_fraction x the Hertz secant stiffness at d_a"},
};

inline constexpr TangentialEntry kTangentialModels[] = {
    {"mindlin", TangentialModel::Mindlin, {}, "Mindlin no-slip spring S_t = 8 G* a, incremental force history"},
    {"mindlin_rescale", TangentialModel::MindlinRescale, {},
     "mindlin, the stored force scaled by a(t)/a(t-dt) on unloading (LAMMPS mindlin_rescale/force)"},
};

inline constexpr JkrBreakEntry kJkrBreaks[] = {
    {"displacement", JkrBreak::Displacement, {}, "break at the end of the stable branch, -(5/6) pi w R*"},
    {"force", JkrBreak::Force, {}, "break at the force minimum, -(3/2) pi w R* (as LAMMPS)"},
};

inline constexpr DampingEntry kDampingModels[] = {
    {"edem", DampingModel::Edem, {"restitution"}, "Tsuji/EDEM mapping; the normal force may turn tensile",
     &edem_damping_factor, false, false},
    {"yade", DampingModel::Yade, {"restitution"}, "Thornton et al. (2013) polynomial as YADE; clipped at >= 0",
     &yade_damping_factor, true, true},
    {"exact", DampingModel::Exact, {"restitution"}, "the factor that rebounds with exactly e; clipped at >= 0",
     &exact_damping_factor, true, false},
#ifdef YADEEXT_TOY_MODEL
    {"toy_linear", kToyDamping, {"restitution"}, "test-only: factor = 2 (1 - e), clipped at >= 0",
     &toy_linear_damping_factor, true, false},
#endif
};

// The entry of an enum value; std::invalid_argument for a value no entry has.
template <class Table, class Enum>
constexpr const auto& entry_of(const Table& table, Enum value, const char* family) {
    for (const auto& e : table)
        if (e.value == value) return e;
    throw std::invalid_argument(std::string(family) + ": no registered model has the value " +
                                std::to_string(static_cast<int>(value)));
}

inline const DampingEntry& damping(DampingModel value) { return entry_of(kDampingModels, value, "damping model"); }

}  // namespace yadeext::contact::registry
