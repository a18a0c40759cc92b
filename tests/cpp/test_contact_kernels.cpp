// Unit tests of the header-only contact sub-models, each alone (no engine).
#include <gtest/gtest.h>

#include <cmath>

#include "yadeext/contact/contact_law.hpp"
#include "yadeext/contact/pair_table.hpp"
#include "yadeext/contact/restitution.hpp"

using namespace yadeext;
using namespace yadeext::contact;

TEST(Hertz, ForceStiffnessEnergyMatchClosedForm) {
    HertzParams p{1.0e9};
    const double R = 0.01, d = 1e-5;
    const HertzResult r = hertz_normal(p, R, d);
    EXPECT_NEAR(r.force, 4.0 / 3.0 * 1e9 * std::sqrt(R) * std::pow(d, 1.5), 1e-12 * r.force);
    EXPECT_NEAR(r.stiffness, 2.0 * 1e9 * std::sqrt(R * d), 1e-12 * r.stiffness);
    EXPECT_NEAR(r.energy, 8.0 / 15.0 * 1e9 * std::sqrt(R) * std::pow(d, 2.5), 1e-12 * r.energy);
    // stiffness is the derivative of the force (central difference, relative 1e-6)
    const double h = 1e-9;
    const double fd = (hertz_normal(p, R, d + h).force - hertz_normal(p, R, d - h).force) / (2 * h);
    EXPECT_NEAR(fd, r.stiffness, 1e-6 * r.stiffness);
    EXPECT_EQ(hertz_normal(p, R, -1e-6).force, 0.0);
}

TEST(Damping, EdemFactorMatchesFormula) {
    const double e = 0.3, le = std::log(e);
    EXPECT_NEAR(edem_damping_factor(e), 2.0 * std::sqrt(5.0 / 6.0) * (-le) / std::sqrt(le * le + M_PI * M_PI), 1e-14);
    EXPECT_EQ(edem_damping_factor(1.0), 0.0);
}

TEST(Damping, YadeFactorMatchesReferenceValues) {
    // betan values printed by YADE 2023.02a (references.md section 1); factor = 2 betan
    EXPECT_NEAR(yade_damping_factor(0.1) / 2.0, 1.1343, 2e-4);
    EXPECT_NEAR(yade_damping_factor(0.3) / 2.0, 0.4536, 2e-4);
    EXPECT_NEAR(yade_damping_factor(0.5) / 2.0, 0.2330, 2e-4);
    EXPECT_NEAR(yade_damping_factor(0.7) / 2.0, 0.1117, 2e-4);
    EXPECT_NEAR(yade_damping_factor(0.9) / 2.0, 0.0313, 2e-4);
}

TEST(Damping, ExactFactorReproducesRestitution) {
    for (double e : {0.05, 0.1, 0.3, 0.5, 0.7, 0.9, 0.95, 0.99}) {
        const double f = exact_damping_factor(e);
        EXPECT_NEAR(hertz_restitution_clipped(f), e, 1e-6) << "e = " << e;
    }
    EXPECT_NEAR(hertz_restitution_clipped(0.0), 1.0, 1e-6);
}

TEST(Tangential, RotationKeepsMagnitudeAndRemovesNormalPart) {
    const Vec3 h{1.0, 2.0, 0.5};
    const Vec3 n{0.0, 0.0, 1.0};
    const Vec3 r = rotate_into_tangent_plane(h, n);
    EXPECT_NEAR(norm(r), norm(h), 1e-12);
    EXPECT_NEAR(dot(r, n), 0.0, 1e-12);
}

TEST(Friction, StaticThenDynamicThenStick) {
    FrictionParams p{0.6, 0.4};
    const double fn = 10.0, kt = 1000.0;
    // below mu_s: sticks
    const Vec3 zero{0, 0, 0};
    FrictionResult r = coulomb_limit(p, Vec3{5.9, 0, 0}, zero, fn, false, kt);
    EXPECT_FALSE(r.sliding);
    EXPECT_NEAR(r.elastic_force.x, 5.9, 1e-12);
    // above mu_s: slides and drops to mu_d
    const Vec3 old{5.9, 0, 0};
    r = coulomb_limit(p, Vec3{6.1, 0, 0}, old, fn, false, kt);
    EXPECT_TRUE(r.sliding);
    EXPECT_NEAR(r.elastic_force.x, 4.0, 1e-12);
    // midpoint work 0.5*(5.9+4.0)*0.2 plus the spring energy released from 5.9 to 4.0
    EXPECT_NEAR(r.dissipated, (0.5 * (5.9 + 4.0) * 0.2 - 0.5 * (16.0 - 5.9 * 5.9)) / kt, 1e-12);
    // while sliding the limit is mu_d
    r = coulomb_limit(p, Vec3{4.5, 0, 0}, Vec3{4.0, 0, 0}, fn, true, kt);
    EXPECT_TRUE(r.sliding);
    EXPECT_NEAR(r.elastic_force.x, 4.0, 1e-12);
    // steady sliding: D = mu_d Fn * slip, slip = (4.5 - 4.0)/kt
    EXPECT_NEAR(r.dissipated, 4.0 * 0.5 / kt, 1e-12);
    // unloading below mu_d Fn sticks again
    r = coulomb_limit(p, Vec3{3.9, 0, 0}, Vec3{4.0, 0, 0}, fn, true, kt);
    EXPECT_FALSE(r.sliding);
}

TEST(Rolling, ModelAOpposesRollingAndNeverReverses) {
    RollingParams p{RollingModel::ModelA, 0.1, 0.0};
    RollingInput in{};
    in.omega_i = Vec3{0.0, 2.0, 0.0};
    in.omega_j = Vec3{0.0, 0.0, 0.0};
    in.normal = Vec3{0, 0, 1};
    in.normal_force = 10.0;
    in.lever_i = 0.01;
    in.inv_inertia_i = 1.0 / 4e-6;
    in.dt = 1e-6;
    Vec3 hist{};
    bool lim = false;
    RollingResult r = rolling_resistance(p, in, hist, lim);
    EXPECT_NEAR(r.torque_i.y, -0.1 * 10.0 * 0.01, 1e-15);
    // huge dt: the cap brings omega to zero, not beyond
    in.dt = 1.0;
    r = rolling_resistance(p, in, hist, lim);
    const double domega = r.torque_i.y * in.inv_inertia_i * in.dt;
    EXPECT_NEAR(domega, -2.0, 1e-12);
}

TEST(Rolling, ModelCSpringCapsAtPlasticLimit) {
    RollingParams p{RollingModel::ModelC, 0.2, 0.3};
    RollingInput in{};
    in.omega_i = Vec3{1.0, 0.0, 0.0};
    in.omega_j = Vec3{0.0, 0.0, 0.0};
    in.normal = Vec3{0, 0, 1};
    in.normal_force = 5.0;
    in.secant_stiffness = 1e5;
    in.effective_radius = 0.005;
    in.rolling_inertia = 1e-7;
    in.dt = 1e-3;
    Vec3 hist{};
    bool lim = false;
    for (int k = 0; k < 10000; ++k) rolling_resistance(p, in, hist, lim);
    EXPECT_TRUE(lim);
    EXPECT_NEAR(norm(hist), 0.2 * 0.005 * 5.0, 1e-12);
    EXPECT_LT(hist.x, 0.0);
}

TEST(Damping, ClosedFormAgreesWithDirectIntegration) {
    for (double xi : {0.05, 0.2, 0.5, 0.9, 1.0, 1.3, 2.0}) {
        const double f = 2.0 * std::sqrt(5.0 / 6.0) * xi;
        EXPECT_NEAR(clipped_restitution_from_ratio(xi), hertz_restitution_clipped(f), 2e-6) << "xi = " << xi;
    }
}

TEST(ContactLaw, NoAttractionWithoutAdhesion) {
    PairParams p;
    p.hertz.effective_modulus = 1e8;
    p.mindlin.effective_shear_modulus = 4e7;
    p.normal_damping.factor = 2.0;
    ContactState s;
    s.normal = Vec3{0, 0, 1};
    s.overlap = 1e-7;
    s.rel_velocity = Vec3{0, 0, 5.0};  // separating fast: damping would pull
    s.effective_radius = 0.005;
    s.effective_mass = 1e-3;
    s.dt = 1e-6;
    ContactHistory h;
    const ContactOutput o = evaluate_contact(p, s, h);
    EXPECT_GE(o.normal_force, 0.0);
    EXPECT_GE(o.force_i.z, 0.0);
}

TEST(PairTable, SymmetricAndEffectiveModuli) {
    PairTable t;
    Material a{"a", 2600, 0.24e9, 0.3}, b{"b", 7850, 100e9, 0.3};
    const int ia = t.add_material(a), ib = t.add_material(b);
    PairSpec s;
    s.restitution = 0.3;
    s.friction_static = 0.5;
    s.friction_dynamic = 0.4;
    t.set_pair(ia, ib, s);
    EXPECT_TRUE(t.is_set(ib, ia));
    EXPECT_FALSE(t.is_set(ia, ia));
    const double es = 1.0 / ((1 - 0.09) / 0.24e9 + (1 - 0.09) / 100e9);
    EXPECT_NEAR(t.get(ib, ia).hertz.effective_modulus, es, 1e-9 * es);
    const double ga = 0.24e9 / 2.6, gb = 100e9 / 2.6;
    const double gs = 1.0 / (1.7 / ga + 1.7 / gb);
    EXPECT_NEAR(t.get(ia, ib).mindlin.effective_shear_modulus, gs, 1e-9 * gs);
    // adding a material keeps existing pairs
    t.add_material(Material{"c", 1000, 1e9, 0.25});
    EXPECT_TRUE(t.is_set(ia, ib));
    EXPECT_NEAR(t.get(ia, ib).friction.dynamic_coefficient, 0.4, 0);
}
