// Tangential model mindlin_rescale (tangential.hpp): at a fixed tangential displacement, unloading scales the
// stored spring force by a_new/a_old (= S_t,new/S_t,old), loading leaves it as it is, and the default model
// "mindlin" keeps the stored force and never writes the new history field.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "yadeext/contact/contact_law.hpp"
#include "yadeext/contact/pair_table.hpp"
#include "yadeext/contact/registry.hpp"

using namespace yadeext;
using namespace yadeext::contact;

namespace {

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

PairParams pair(TangentialModel model) {
    const Material m{"glass", 2500.0, 7e10, 0.22};
    PairSpec s;
    s.restitution = 0.5;
    s.friction_static = s.friction_dynamic = 5.0;  // far from sliding: the spring alone
    s.tangential_damping = false;                   // the output tangential force is the stored one
    s.tangential_model = model;
    return make_pair_params(m, m, s);
}

ContactState state(double overlap, const Vec3& rel_velocity) {
    ContactState c;
    c.normal = Vec3{0.0, 0.0, 1.0};  // the stored force lies in the x-y plane: the rotation is exact
    c.overlap = overlap;
    c.rel_velocity = rel_velocity;
    c.lever_i = c.lever_j = 0.005;
    c.effective_radius = 0.0025;  // R* of two 5 mm spheres, m
    c.effective_mass = 1e-3;
    c.dt = 1e-6;
    return c;
}

double stiffness(const PairParams& p, double overlap) {  // S_t as the kernel forms it
    return p.tangential_stiffness_ratio * hertz_normal(p.hertz, 0.0025, overlap).stiffness;
}

}  // namespace

TEST(MindlinRescale, UnloadingScalesByContactRadiusRatioLoadingDoesNot) {
    const PairParams p = pair(TangentialModel::MindlinRescale);
    const double d1 = 2e-6, d2 = 0.5e-6, d3 = 1.5e-6;  // overlaps, m: load, unload, reload
    ContactHistory h;
    // step 1 (fresh contact, S_t,prev = 0): the spring built by one tangential step, nothing scaled
    evaluate_contact(p, state(d1, Vec3{0.3, -0.1, 0.0}), h);
    const Vec3 f1 = h.tangential_force;
    const double k1 = stiffness(p, d1);
    ASSERT_GT(norm(f1), 0.0);
    EXPECT_TRUE(same_bits(h.tangential_stiffness_prev, k1));
    EXPECT_TRUE(same_bits(f1.x, -(k1 * 1e-6) * 0.3));
    // step 2: unloading at a fixed tangential displacement (no tangential velocity): F scaled by k2/k1
    ContactOutput o = evaluate_contact(p, state(d2, Vec3{}), h);
    const double k2 = stiffness(p, d2);
    EXPECT_TRUE(same_bits(h.tangential_force.x, (k2 / k1) * f1.x));
    EXPECT_TRUE(same_bits(h.tangential_force.y, (k2 / k1) * f1.y));
    EXPECT_EQ(h.tangential_force.z, 0.0);
    EXPECT_TRUE(same_bits(h.tangential_stiffness_prev, k2));
    // ... which is a_new/a_old = sqrt(d2/d1) to rounding
    EXPECT_NEAR(h.tangential_force.x / f1.x, std::sqrt(d2 / d1), 4e-16);
    EXPECT_TRUE(same_bits(o.force_i.x, h.tangential_force.x));  // the output carries it (no damping)
    // step 3: loading again: the stored force is kept as it is
    const Vec3 f2 = h.tangential_force;
    evaluate_contact(p, state(d3, Vec3{}), h);
    EXPECT_TRUE(same_bits(h.tangential_force.x, f2.x));
    EXPECT_TRUE(same_bits(h.tangential_force.y, f2.y));
    EXPECT_TRUE(same_bits(h.tangential_stiffness_prev, stiffness(p, d3)));
    // the same overlap twice: no scaling either (S_t = S_t,prev)
    evaluate_contact(p, state(d3, Vec3{}), h);
    EXPECT_TRUE(same_bits(h.tangential_force.x, f2.x));
}

TEST(MindlinRescale, DefaultMindlinKeepsTheStoredForceAndTheFieldUntouched) {
    const PairParams p = pair(TangentialModel::Mindlin);
    ContactHistory h;
    evaluate_contact(p, state(2e-6, Vec3{0.3, -0.1, 0.0}), h);
    const Vec3 f1 = h.tangential_force;
    evaluate_contact(p, state(0.5e-6, Vec3{}), h);
    EXPECT_TRUE(same_bits(h.tangential_force.x, f1.x));
    EXPECT_TRUE(same_bits(h.tangential_force.y, f1.y));
    EXPECT_EQ(h.tangential_stiffness_prev, 0.0);  // not written
    // nor read: a value left there changes nothing
    ContactHistory a = h, b = h;
    b.tangential_stiffness_prev = 1e9;
    const ContactOutput oa = evaluate_contact(p, state(0.25e-6, Vec3{0.1, 0.2, 0.0}), a);
    const ContactOutput ob = evaluate_contact(p, state(0.25e-6, Vec3{0.1, 0.2, 0.0}), b);
    EXPECT_TRUE(same_bits(oa.force_i.x, ob.force_i.x) && same_bits(oa.force_i.y, ob.force_i.y));
    EXPECT_TRUE(same_bits(a.tangential_force.x, b.tangential_force.x));
    EXPECT_EQ(b.tangential_stiffness_prev, 1e9);
}

TEST(MindlinRescale, SeparationStartsAFreshSpring) {
    // an adhesive (DMT) pair that stops touching resets the springs, the previous stiffness with them
    const Material m{"glass", 2500.0, 7e10, 0.22};
    PairSpec s;
    s.friction_static = s.friction_dynamic = 5.0;
    s.damping_model = DampingModel::Exact;
    s.tangential_model = TangentialModel::MindlinRescale;
    s.adhesion.model = AdhesionModel::Jkr;
    s.adhesion.work_of_adhesion = 0.05;
    const PairParams p = make_pair_params(m, m, s);
    ContactHistory h;
    evaluate_contact(p, state(2e-6, Vec3{0.3, 0.0, 0.0}), h);
    ASSERT_GT(h.tangential_stiffness_prev, 0.0);
    evaluate_contact(p, state(-1e-3, Vec3{}), h);  // far apart: the neck breaks
    EXPECT_EQ(h.tangential_stiffness_prev, 0.0);
    EXPECT_EQ(norm(h.tangential_force), 0.0);
}

TEST(MindlinRescale, RegisteredWithTheDefaultFirst) {
    ASSERT_EQ(std::size(registry::kTangentialModels), 2u);
    EXPECT_EQ(registry::kTangentialModels[0].name, "mindlin");
    EXPECT_EQ(registry::kTangentialModels[0].value, TangentialModel::Mindlin);
    EXPECT_EQ(registry::kTangentialModels[1].name, "mindlin_rescale");
    EXPECT_EQ(PairSpec{}.tangential_model, TangentialModel::Mindlin);
}
