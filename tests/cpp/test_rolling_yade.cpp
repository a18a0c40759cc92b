// Rolling model "yade" (YADE's Law2_ScGeom_MindlinPhys_Mindlin moment law, rolling.hpp): constant
// stiffness, cap eta R_mean |F_n|, sign and symmetry, rotation of the stored moment, and the inputs
// contact_law.hpp feeds it (|F_n| after damping, R_mean from the contact state).
#include <gtest/gtest.h>

#include <cmath>

#include "yadeext/contact/contact_law.hpp"
#include "yadeext/contact/pair_table.hpp"

using namespace yadeext;
using namespace yadeext::contact;

namespace {

RollingParams yade_params(double eta, double kr) {
    RollingParams p;
    p.model = RollingModel::Yade;
    p.coefficient = eta;
    p.stiffness = kr;
    return p;
}

RollingInput spin_input(const Vec3& omega_i, const Vec3& n, double fn, double mean_radius, double dt) {
    RollingInput in{};
    in.omega_i = omega_i;
    in.omega_j = Vec3{0.0, 0.0, 0.0};
    in.normal = n;
    in.normal_force = fn;
    in.mean_radius = mean_radius;
    in.dt = dt;
    return in;
}

}  // namespace

TEST(RollingYade, StiffnessIsTheConstantKrAndIgnoresNormalStiffness) {
    const double kr = 0.5, dt = 1e-4, eta = 0.1, rm = 0.01, fn = 10.0;  // cap 1e-2 N m
    const RollingParams p = yade_params(eta, kr);
    RollingInput in = spin_input(Vec3{2.0, 0.0, 0.0}, Vec3{0, 0, 1}, fn, rm, dt);
    Vec3 hist{};
    bool lim = true;
    RollingResult r = rolling_resistance(p, in, hist, lim);
    // one step: M = -k_r omega_r dt = -1e-4 N m, on i; -M on j
    EXPECT_DOUBLE_EQ(r.torque_i.x, -kr * 2.0 * dt);
    EXPECT_DOUBLE_EQ(r.torque_j.x, kr * 2.0 * dt);
    EXPECT_EQ(r.torque_i.y, 0.0);
    EXPECT_EQ(r.torque_i.z, 0.0);
    EXPECT_FALSE(lim);
    EXPECT_DOUBLE_EQ(r.stored_energy, r.torque_i.x * r.torque_i.x / (2.0 * kr));
    EXPECT_EQ(r.dissipated, 0.0);
    // 49 more steps (below the cap): linear in the rotation, whatever the normal stiffness, R* or load
    for (int k = 1; k < 50; ++k) {
        in.secant_stiffness = 1e3 * k;
        in.effective_radius = 1e-3 * k;
        in.normal_force = fn * (1.0 + 0.01 * k);
        r = rolling_resistance(p, in, hist, lim);
    }
    EXPECT_NEAR(hist.x, -kr * 2.0 * dt * 50, 1e-15);
    EXPECT_NEAR(r.torque_i.x, -kr * 2.0 * dt * 50, 1e-15);
    EXPECT_FALSE(lim);
    // a twice stiffer spring gives twice the moment
    Vec3 h2{};
    RollingInput in2 = spin_input(Vec3{2.0, 0.0, 0.0}, Vec3{0, 0, 1}, fn, rm, dt);
    for (int k = 0; k < 50; ++k) rolling_resistance(yade_params(eta, 2.0 * kr), in2, h2, lim);
    EXPECT_NEAR(h2.x, 2.0 * hist.x, 1e-15);
}

TEST(RollingYade, CapIsEtaMeanRadiusNormalForceThenUnloadsElastically) {
    const double kr = 0.5, dt = 1e-4, eta = 0.1, rm = 0.015, fn = 4.0;
    const double cap = eta * rm * fn;  // 6e-3 N m
    const RollingParams p = yade_params(eta, kr);
    RollingInput in = spin_input(Vec3{0.0, 3.0, 0.0}, Vec3{0, 0, 1}, fn, rm, dt);
    Vec3 hist{};
    bool lim = false;
    RollingResult r{};
    const double step = kr * 3.0 * dt;  // 1.5e-4 N m per step
    int steps_to_cap = 0;
    while (!lim && steps_to_cap < 1000) {
        r = rolling_resistance(p, in, hist, lim);
        ++steps_to_cap;
    }
    ASSERT_TRUE(lim);
    EXPECT_EQ(steps_to_cap, static_cast<int>(std::ceil(cap / step + 1e-12)));
    EXPECT_NEAR(norm(hist), cap, 1e-15);
    EXPECT_NEAR(hist.y, -cap, 1e-15);  // opposes omega_i - omega_j
    // at the limit every further step dissipates the plastic work cap x the rotation k_r^-1 step
    r = rolling_resistance(p, in, hist, lim);
    EXPECT_TRUE(lim);
    EXPECT_NEAR(r.dissipated, cap * step / kr, 1e-15);
    EXPECT_NEAR(r.torque_i.y, -cap, 1e-15);
    // the cap follows the load: halve F_n -> the moment drops to half the old cap at once
    in.normal_force = 0.5 * fn;
    r = rolling_resistance(p, in, hist, lim);
    EXPECT_NEAR(r.torque_i.y, -0.5 * cap, 1e-15);
    in.normal_force = fn;
    // reversing the rolling unloads elastically: off the limit, one increment per step
    in.omega_i = Vec3{0.0, -3.0, 0.0};
    r = rolling_resistance(p, in, hist, lim);
    EXPECT_FALSE(lim);
    EXPECT_NEAR(r.torque_i.y, -0.5 * cap + step, 1e-15);
    EXPECT_EQ(r.dissipated, 0.0);
}

TEST(RollingYade, NoCapWhereTheLimitIsZeroAsYade) {
    // YADE applies the cap only where eta Rmean |F_n| > 0: eta = 0, or a contact whose damped normal
    // force is clipped to 0, keeps the elastic moment
    const double kr = 0.5, dt = 1e-4;
    for (const auto& c : {std::pair<double, double>{0.0, 10.0}, std::pair<double, double>{0.1, 0.0}}) {
        const RollingParams p = yade_params(c.first, kr);
        RollingInput in = spin_input(Vec3{1.0, 0.0, 0.0}, Vec3{0, 0, 1}, c.second, 0.01, dt);
        Vec3 hist{};
        bool lim = false;
        for (int k = 0; k < 1000; ++k) rolling_resistance(p, in, hist, lim);
        EXPECT_FALSE(lim);
        EXPECT_NEAR(hist.x, -kr * dt * 1000, 1e-14) << "eta " << c.first << " Fn " << c.second;
    }
    // k_r = 0: no moment, the history is cleared
    Vec3 hist{1.0, 0.0, 0.0};
    bool lim = false;
    const RollingResult r = rolling_resistance(yade_params(0.1, 0.0), spin_input(Vec3{1, 0, 0}, Vec3{0, 0, 1}, 1.0, 0.01, dt), hist, lim);
    EXPECT_EQ(norm(r.torque_i), 0.0);
    EXPECT_EQ(norm(hist), 0.0);
}

TEST(RollingYade, SignSymmetryAndNoTwist) {
    const RollingParams p = yade_params(0.1, 0.3);
    const Vec3 n0{0.2, -0.3, 1.0};
    const Vec3 n = (1.0 / norm(n0)) * n0;
    RollingInput a{};
    a.omega_i = Vec3{1.0, 2.0, -0.5};
    a.omega_j = Vec3{-0.5, 0.25, 3.0};
    a.normal = n;
    a.normal_force = 2.0;
    a.mean_radius = 0.01;
    a.dt = 1e-3;
    Vec3 ha{};
    bool la = false;
    const RollingResult ra = rolling_resistance(p, a, ha, la);
    // opposes the bending part of omega_i - omega_j, is tangential, and j gets the opposite
    const Vec3 rel = a.omega_i - a.omega_j;
    const Vec3 bend = rel - dot(rel, n) * n;
    EXPECT_LT(dot(ra.torque_i, bend), 0.0);
    EXPECT_NEAR(norm(ra.torque_i + 0.3 * 1e-3 * bend), 0.0, 1e-16);
    EXPECT_NEAR(dot(ra.torque_i, n), 0.0, 1e-18);
    EXPECT_EQ(norm(ra.torque_i + ra.torque_j), 0.0);
    // the same contact seen from j (normal reversed, bodies swapped): i's and j's torques swap
    RollingInput b = a;
    b.omega_i = a.omega_j;
    b.omega_j = a.omega_i;
    b.normal = -n;
    Vec3 hb{};
    bool lb = false;
    const RollingResult rb = rolling_resistance(p, b, hb, lb);
    EXPECT_NEAR(norm(rb.torque_i - ra.torque_j), 0.0, 1e-18);
    EXPECT_NEAR(norm(rb.torque_j - ra.torque_i), 0.0, 1e-18);
    // a pure twist (relative spin about the normal) gives no moment (YADE's ktwist = 0)
    RollingInput t = a;
    t.omega_i = 4.0 * n;
    t.omega_j = Vec3{0.0, 0.0, 0.0};
    Vec3 ht{};
    bool lt = false;
    EXPECT_LT(norm(rolling_resistance(p, t, ht, lt).torque_i), 1e-18);
}

TEST(RollingYade, StoredMomentFollowsTheNormal) {
    // a moment stored in the tangent plane of n0 = z, the normal then tilted by alpha about x:
    // with no rolling this step, the stored moment is carried rigidly into the new tangent plane
    // (the projection keeps its length), i.e. it equals the rotation of M by alpha about x.
    // YADE's ScGeom::rotate is the first-order version of the same rotation (M - M x (n0 x n)).
    const RollingParams p = yade_params(0.1, 0.3);
    const double alpha = 0.01;
    const Vec3 m0{0.0, 2e-3, 0.0};
    const Vec3 n{0.0, std::sin(alpha), std::cos(alpha)};
    RollingInput in = spin_input(Vec3{0, 0, 0}, n, 10.0, 0.01, 1e-4);
    Vec3 hist = m0;
    bool lim = false;
    const RollingResult r = rolling_resistance(p, in, hist, lim);
    const Vec3 rigid{0.0, 2e-3 * std::cos(alpha), -2e-3 * std::sin(alpha)};
    EXPECT_NEAR(norm(r.torque_i - rigid), 0.0, 1e-18);
    EXPECT_NEAR(dot(hist, n), 0.0, 1e-18);
    EXPECT_NEAR(norm(hist), norm(m0), 1e-18);
    const Vec3 yade_first_order = m0 - cross(m0, cross(Vec3{0, 0, 1}, n));
    EXPECT_LT(norm(yade_first_order - rigid), alpha * alpha * norm(m0));
    // a moment along the new normal (normal turned by 90 degrees) has nothing tangential left
    Vec3 h2{0.0, 0.0, 1e-3};
    RollingInput in2 = spin_input(Vec3{0, 0, 0}, Vec3{0, 0, 1}, 10.0, 0.01, 1e-4);
    EXPECT_EQ(norm(rolling_resistance(p, in2, h2, lim).torque_i), 0.0);
}

TEST(RollingYade, ContactLawFeedsDampedNormalForceAndMeanRadius) {
    // Hertz path, yade damping, no friction: the only torque is the rolling one. Approaching, so the
    // damped normal force exceeds the elastic one; a huge spin puts the spring at its cap at once.
    Material m;
    m.density = 2600.0;
    m.young_modulus = 1e8;
    m.poisson_ratio = 0.3;
    PairSpec s;
    s.restitution = 0.3;
    s.friction_static = s.friction_dynamic = 0.0;
    s.damping_model = DampingModel::Yade;
    s.rolling_model = RollingModel::Yade;
    s.rolling_friction = 0.05;
    s.rolling_stiffness = 2.0;
    const PairParams pp = make_pair_params(m, m, s);
    EXPECT_EQ(pp.rolling.model, RollingModel::Yade);
    EXPECT_EQ(pp.rolling.stiffness, 2.0);
    EXPECT_EQ(pp.rolling.coefficient, 0.05);
    ContactState cs;
    cs.normal = Vec3{0, 0, 1};
    cs.overlap = 1e-5;
    cs.rel_velocity = Vec3{0.0, 0.0, -0.5};
    cs.omega_i = Vec3{1e4, 0.0, 0.0};
    cs.effective_radius = 0.005;
    cs.mean_radius = 0.012;
    cs.effective_mass = 1e-3;
    cs.lever_i = cs.lever_j = 0.01;
    cs.dt = 1e-6;
    ContactHistory h;
    const ContactOutput o = evaluate_contact(pp, cs, h);
    const double fel = hertz_normal(pp.hertz, cs.effective_radius, cs.overlap).force;
    ASSERT_GT(o.normal_force, 1.1 * fel);  // damping adds to the load
    EXPECT_TRUE(h.flags & kRollingAtLimit);
    EXPECT_NEAR(o.torque_i.x, -0.05 * 0.012 * o.normal_force, 1e-15 * o.normal_force);
    EXPECT_NEAR(o.torque_j.x, 0.05 * 0.012 * o.normal_force, 1e-15 * o.normal_force);
    EXPECT_NEAR(h.rolling_torque.x, o.torque_i.x, 0.0);
}

TEST(RollingYade, DmtCapUsesTheNormalForceNotTheCoulombLoad) {
    // YADE caps the moment at maxBendPl |phys.normalForce| also with includeAdhesion, while its
    // Coulomb load is F_ad + |F_n|: near the DMT equilibrium |F_n| << F_ad, so the two differ a lot
    Material m;
    m.density = 2600.0;
    m.young_modulus = 1e7;
    m.poisson_ratio = 0.3;
    PairSpec s;
    s.restitution = 0.5;
    s.friction_static = s.friction_dynamic = 0.0;
    s.damping_model = DampingModel::Yade;
    s.rolling_model = RollingModel::Yade;
    s.rolling_friction = 0.05;
    s.rolling_stiffness = 2.0;
    s.adhesion.model = AdhesionModel::Dmt;
    s.adhesion.work_of_adhesion = 1.0;
    const PairParams pp = make_pair_params(m, m, s);
    ContactState cs;
    cs.normal = Vec3{0, 0, 1};
    cs.effective_radius = 5e-4;
    cs.mean_radius = 1e-3;
    cs.effective_mass = 1e-6;
    cs.lever_i = cs.lever_j = 1e-3;
    cs.dt = 1e-7;
    cs.omega_i = Vec3{1e6, 0.0, 0.0};
    const double fad = 2.0 * M_PI * cs.effective_radius * 1.0;  // 2 pi R* w
    // overlap where the elastic force is 1.2 F_ad: F_n = +0.2 F_ad, load 1.2 F_ad
    const double k = (4.0 / 3.0) * pp.hertz.effective_modulus * std::sqrt(cs.effective_radius);
    cs.overlap = std::pow(1.2 * fad / k, 2.0 / 3.0);
    ContactHistory h;
    const ContactOutput o = evaluate_contact(pp, cs, h);
    ASSERT_NEAR(o.normal_force, 0.2 * fad, 1e-9 * fad);
    EXPECT_TRUE(h.flags & kRollingAtLimit);
    EXPECT_NEAR(o.torque_i.x, -0.05 * 1e-3 * 0.2 * fad, 1e-12 * fad * 5e-5);
}
