// The model registry (yadeext/registry.hpp): one entry per enum value, unique names, and the damping
// entries' mappings exactly those of restitution.hpp (make_pair_params takes them from the registry).
#include <gtest/gtest.h>

#include <set>
#include <string>

#include "yadeext/contact/pair_table.hpp"
#include "yadeext/registry.hpp"

namespace reg = yadeext::contact::registry;
using namespace yadeext::contact;

namespace {

template <class Table>
void expect_unique(const Table& table, const char* family) {
    std::set<std::string> names;
    std::set<int> values;
    for (const auto& m : table) {
        EXPECT_FALSE(m.name.empty()) << family;
        EXPECT_TRUE(names.insert(std::string(m.name)).second) << family << ": name " << m.name << " twice";
        EXPECT_TRUE(values.insert(static_cast<int>(m.value)).second) << family << ": value of " << m.name << " twice";
        EXPECT_FALSE(m.summary.empty()) << family << " " << m.name;
        bool gap = false;  // parameters fill the first slots
        for (const auto& p : m.parameters) {
            if (p.empty()) gap = true;
            else EXPECT_FALSE(gap) << family << " " << m.name << ": a parameter after an empty slot";
        }
    }
}

}  // namespace

TEST(Registry, NamesAndValuesAreUnique) {
    expect_unique(reg::kRollingModels, "rolling");
    expect_unique(reg::kAdhesionModels, "adhesion");
    expect_unique(reg::kJkrBreaks, "jkr break");
    expect_unique(reg::kDampingModels, "damping");
    expect_unique(yadeext::registry::kIntegrators, "integrator");
}

TEST(Registry, EveryEnumValueHasItsEntry) {
    for (RollingModel v : {RollingModel::None, RollingModel::ModelA, RollingModel::ModelC, RollingModel::Yade})
        EXPECT_EQ(reg::entry_of(reg::kRollingModels, v, "rolling").value, v);
    for (AdhesionModel v : {AdhesionModel::None, AdhesionModel::Jkr, AdhesionModel::Dmt, AdhesionModel::Constant,
                            AdhesionModel::Linear})
        EXPECT_EQ(reg::entry_of(reg::kAdhesionModels, v, "adhesion").value, v);
    for (DampingModel v : {DampingModel::Edem, DampingModel::Yade, DampingModel::Exact}) EXPECT_EQ(reg::damping(v).value, v);
    EXPECT_THROW(reg::damping(static_cast<DampingModel>(77)), std::invalid_argument);
    EXPECT_THROW(reg::entry_of(yadeext::registry::kIntegrators, static_cast<yadeext::engine::Integrator>(9), "integrator"),
                 std::invalid_argument);
}

TEST(Registry, DampingEntriesAreTheRestitutionMappings) {
    for (DampingModel v : {DampingModel::Edem, DampingModel::Yade, DampingModel::Exact}) {
        const reg::DampingEntry& d = reg::damping(v);
        EXPECT_EQ(d.clips_attraction, clips_attraction(v));
        EXPECT_EQ(d.yade_style, v == DampingModel::Yade);
        for (double e = 0.02; e <= 1.0; e += 0.0137) EXPECT_EQ(d.factor(e), damping_factor(v, e)) << d.name << " e=" << e;
    }
}

TEST(Registry, PairParamsTakeTheDampingFromTheRegistry) {
    Material m;
    m.density = 2600; m.young_modulus = 1e8; m.poisson_ratio = 0.3;
    for (DampingModel v : {DampingModel::Edem, DampingModel::Yade, DampingModel::Exact}) {
        PairSpec s;
        s.restitution = 0.35;
        s.damping_model = v;
        const PairParams p = make_pair_params(m, m, s);
        EXPECT_EQ(p.normal_damping.factor, damping_factor(v, 0.35));
        EXPECT_EQ(p.normal_damping.clip_attraction, clips_attraction(v));
        EXPECT_EQ(p.normal_damping.yade_style, v == DampingModel::Yade);
    }
}
