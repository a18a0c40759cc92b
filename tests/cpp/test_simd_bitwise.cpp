// The vectorised contact law (simd_contacts.hpp) against the scalar kernels (contact_law.hpp), bit for bit,
// on every SIMD target this CPU supports: random contact states for every rolling model, every adhesion
// model, every damping mapping, with and without tangential damping, sticking and sliding, fresh and carried
// histories, sphere-sphere and sphere-wall states.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "yadeext/contact/contact_law.hpp"
#include "yadeext/contact/pair_table.hpp"
#include "yadeext/engine/simd_contacts.hpp"

using namespace yadeext;
using namespace yadeext::contact;
namespace simd = yadeext::engine::simd;

namespace {

struct Model {
    RollingModel rolling;
    AdhesionModel adhesion;
    JkrBreak jkr_break;
    DampingModel damping;
    bool tangential_damping;
    double mu_s, mu_d;
    TangentialModel tangential = TangentialModel::Mindlin;
};

std::string describe(const Model& m) {
    return "rolling " + std::to_string(int(m.rolling)) + " adhesion " + std::to_string(int(m.adhesion)) + " break " +
           std::to_string(int(m.jkr_break)) + " damping " + std::to_string(int(m.damping)) + " tdamp " +
           std::to_string(int(m.tangential_damping)) + " mu " + std::to_string(m.mu_s) + "/" + std::to_string(m.mu_d) +
           " tangential " + std::to_string(int(m.tangential));
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Structure-of-arrays buffers for n states.
struct Batch {
    explicit Batch(size_t n) : n(n) {
        for (auto* v : {&nx, &ny, &nz, &ov, &vx, &vy, &vz, &wix, &wiy, &wiz, &wjx, &wjy, &wjz, &li, &lj, &R, &m, &iii,
                        &iij, &Ir, &Rm, &mref, &tx, &ty, &tz, &rx, &ry, &rz, &root, &fx, &fy, &fz, &tix, &tiy, &tiz, &tjx,
                        &tjy, &tjz, &fn, &el, &dd, &fd, &rd, &ad, &kp})
            v->assign(n, 0.0);
        flags.assign(n, 0);
        jkr.assign(n, JkrConstants{});
    }
    size_t n;
    std::vector<double> nx, ny, nz, ov, vx, vy, vz, wix, wiy, wiz, wjx, wjy, wjz, li, lj, R, m, iii, iij, Ir, Rm, mref;
    std::vector<double> tx, ty, tz, rx, ry, rz, root, kp;
    std::vector<uint64_t> flags;
    std::vector<JkrConstants> jkr;
    std::vector<double> fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz, fn, el, dd, fd, rd, ad;

    void put(size_t i, const ContactState& s, const ContactHistory& h) {
        nx[i] = s.normal.x; ny[i] = s.normal.y; nz[i] = s.normal.z; ov[i] = s.overlap;
        vx[i] = s.rel_velocity.x; vy[i] = s.rel_velocity.y; vz[i] = s.rel_velocity.z;
        wix[i] = s.omega_i.x; wiy[i] = s.omega_i.y; wiz[i] = s.omega_i.z;
        wjx[i] = s.omega_j.x; wjy[i] = s.omega_j.y; wjz[i] = s.omega_j.z;
        li[i] = s.lever_i; lj[i] = s.lever_j; R[i] = s.effective_radius; m[i] = s.effective_mass;
        iii[i] = s.inv_inertia_i; iij[i] = s.inv_inertia_j; Ir[i] = s.rolling_inertia; Rm[i] = s.mean_radius;
        mref[i] = s.reference_mass;
        if (s.jkr) jkr[i] = *s.jkr;
        tx[i] = h.tangential_force.x; ty[i] = h.tangential_force.y; tz[i] = h.tangential_force.z;
        rx[i] = h.rolling_torque.x; ry[i] = h.rolling_torque.y; rz[i] = h.rolling_torque.z;
        flags[i] = h.flags;
        root[i] = static_cast<double>(h.jkr_root);
        kp[i] = h.tangential_stiffness_prev;
    }
    void run(const simd::LawUniform& u, bool with_jkr) {
        simd::StateSoA s{nx.data(), ny.data(), nz.data(), ov.data(), vx.data(), vy.data(), vz.data(), wix.data(),
                         wiy.data(), wiz.data(), wjx.data(), wjy.data(), wjz.data(), li.data(), lj.data(), R.data(),
                         m.data(), iii.data(), iij.data(), Ir.data(), Rm.data(), mref.data(),
                         with_jkr ? jkr.data() : nullptr};
        simd::HistSoA h{tx.data(), ty.data(), tz.data(), rx.data(), ry.data(), rz.data(), flags.data(), root.data(),
                          kp.data()};
        simd::OutSoA o{fx.data(), fy.data(), fz.data(), tix.data(), tiy.data(), tiz.data(), tjx.data(), tjy.data(),
                       tjz.data(), fn.data(), el.data(), dd.data(), fd.data(), rd.data(), ad.data()};
        simd::evaluate_soa(u, n, s, h, h, o);  // history updated in place
    }
};

// Random contact states around the pair's physics (Hertz scale, friction limits, JKR branch), for a
// sphere-sphere pair (wall = false) or a sphere-wall contact (lever_j = 0, a moving/rotating wall).
struct Generator {
    std::mt19937_64 rng;
    explicit Generator(uint64_t seed) : rng(seed) {}
    double uni(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
    double logu(double a, double b) { return std::exp(uni(std::log(a), std::log(b))); }
    bool coin(double p) { return uni(0.0, 1.0) < p; }
    Vec3 vec(double s) { return Vec3{uni(-s, s), uni(-s, s), uni(-s, s)}; }
    Vec3 unit() {
        for (;;) {
            const Vec3 v = vec(1.0);
            const double l = norm(v);
            if (l > 0.1 && l < 1.0) return (1.0 / l) * v;
        }
    }

    void make(const PairParams& p, const Model& md, double dt, bool wall, ContactState& s, ContactHistory& h,
              JkrConstants& jc) {
        const double ri = logu(1e-3, 2e-2), rj = wall ? 0.0 : logu(1e-3, 2e-2);
        const double R = wall ? ri : ri * rj / (ri + rj);
        const double E = p.hertz.effective_modulus;
        const double rho = 2600.0;
        const double mi = rho * 4.0 / 3.0 * M_PI * ri * ri * ri, mj = wall ? 0.0 : rho * 4.0 / 3.0 * M_PI * rj * rj * rj;
        s.effective_radius = R;
        s.effective_mass = wall ? mi : mi * mj / (mi + mj);
        s.dt = dt;
        s.normal = unit();
        // overlap: mostly touching (Hertz scale 1e-5 .. 1e-2 R), some at exactly 0, some across a gap
        const double r = uni(0.0, 1.0);
        double ov = R * logu(1e-6, 3e-2);
        if (r < 0.04) ov = 0.0;
        else if (r < 0.2) ov = -R * logu(1e-7, 2e-2);
        if (md.adhesion == AdhesionModel::Jkr && p.adhesion.work_of_adhesion > 0.0) {
            jc = jkr_constants(p.adhesion.work_of_adhesion, R, E, md.jkr_break);
            s.jkr = &jc;
            const double y = jc.scales.overlap;
            const double q = uni(0.0, 1.0);  // around the branch: break, pull-off, zero, loaded
            if (q < 0.35) ov = jc.delta_c + y * uni(-0.5, 5.0);
            else if (q < 0.45) ov = jc.break_overlap * (1.0 + uni(-1e-12, 1e-12));
            else if (q < 0.5) ov = jc.delta_c;
        } else {
            s.jkr = nullptr;
        }
        if (is_distance_model(md.adhesion) && coin(0.2)) ov = -p.adhesion.adhesive_distance * uni(0.0, 1.3);
        s.overlap = ov;
        s.lever_i = wall ? ri - ov : ri - 0.5 * ov;
        s.lever_j = wall ? 0.0 : rj - 0.5 * ov;
        s.rel_velocity = coin(0.05) ? Vec3{0.0, 0.0, 0.0} : vec(coin(0.5) ? 0.5 : 1e-3);
        if (coin(0.05)) s.rel_velocity = uni(-1.0, 1.0) * s.normal;  // purely normal
        s.omega_i = coin(0.1) ? Vec3{0.0, 0.0, 0.0} : vec(coin(0.5) ? 50.0 : 0.1);
        s.omega_j = wall ? (coin(0.7) ? Vec3{0.0, 0.0, 0.0} : vec(2.0)) : vec(coin(0.5) ? 50.0 : 0.1);
        if (coin(0.05)) s.omega_j = s.omega_i;  // no relative rolling
        s.inv_inertia_i = coin(0.05) ? 0.0 : 1.0 / (0.4 * mi * ri * ri);
        s.inv_inertia_j = wall ? 0.0 : (coin(0.05) ? 0.0 : 1.0 / (0.4 * mj * rj * rj));
        const double ii = 1.4 * mi * ri * ri, ij = 1.4 * mj * rj * rj;
        s.rolling_inertia = md.rolling == RollingModel::None ? 0.0 : (wall ? ii : ii * ij / (ii + ij));
        s.mean_radius = wall ? 0.5 * (kYadeFacetRadiusFactor * ri + ri) : 0.5 * (ri + rj);
        s.reference_mass = wall ? mi : adhesion_reference_mass(mi, mj);
        s.gravity_magnitude = 9.81;
        // history: a tangential force around the Coulomb limit (both sides), or none, or along the normal
        const double fscale = (4.0 / 3.0) * E * std::sqrt(R) * std::pow(std::fabs(ov) + 1e-9 * R, 1.5) + 1e-6;
        const double hs = uni(0.0, 1.0);
        if (hs < 0.2) h.tangential_force = Vec3{0.0, 0.0, 0.0};
        else if (hs < 0.25) h.tangential_force = (fscale * uni(-1.0, 1.0)) * s.normal;
        else h.tangential_force = (fscale * md.mu_s * logu(0.05, 3.0)) * unit();
        const double rs = uni(0.0, 1.0);
        if (rs < 0.3) h.rolling_torque = Vec3{0.0, 0.0, 0.0};
        else h.rolling_torque = (fscale * R * logu(1e-3, 2.0)) * unit();
        h.flags = static_cast<unsigned>(rng() & 7u);
        const double js = uni(0.0, 1.0);
        h.jkr_root = js < 0.3 ? 0.0f : (js < 0.8 ? static_cast<float>(uni(0.0, 2.0)) : static_cast<float>(logu(1e-8, 1e3)));
        if (s.jkr && js >= 0.6 && js < 0.8) {  // warm start near the root (1 or 2 Halley steps)
            const double e = (ov - s.jkr->delta_c) / s.jkr->scales.overlap;
            if (e > 0.0) h.jkr_root = static_cast<float>(jkr_solve_excess(e) * (1.0 + uni(-1e-3, 1e-3)));
        }
        // the last step's S_t: none (fresh), this step's Hertz S_t exactly (neither side), or about it (the
        // contact unloads or loads); the default model must carry any value through untouched
        const double kt = p.tangential_stiffness_ratio * hertz_normal(p.hertz, R, ov).stiffness;
        const double ks = uni(0.0, 1.0);
        h.tangential_stiffness_prev = ks < 0.15 ? 0.0 : (ks < 0.25 ? kt : (kt + 1e-3) * logu(0.3, 3.0));
    }
};

struct Counts {
    long states = 0, sliding = 0, sticking = 0, rolling_limit = 0, attached = 0, broken = 0, gap = 0, rescaled = 0;
};

// n random states of one model through evaluate_contact and through the lanes; every output bit equal.
void check_model(const Model& md, const std::string& target, uint64_t seed, size_t n, Counts& c) {
    Material a{"a", 2600.0, 0.24e9, 0.3}, b{"b", 7800.0, 2.1e11, 0.29};
    Generator g(seed);
    const bool same = g.coin(0.5);
    PairSpec spec;
    spec.restitution = g.uni(0.1, 0.95);
    spec.friction_static = md.mu_s;
    spec.friction_dynamic = md.mu_d;
    spec.rolling_model = md.rolling;
    spec.rolling_friction = md.rolling == RollingModel::Yade ? g.uni(0.05, 1.0) : g.uni(0.01, 0.5);
    spec.rolling_damping = g.coin(0.7) ? g.uni(0.05, 0.5) : 0.0;
    spec.rolling_stiffness = g.logu(1e-4, 1.0);
    spec.damping_model = md.damping;
    spec.tangential_damping = md.tangential_damping;
    spec.adhesion.model = md.adhesion;
    spec.adhesion.break_control = md.jkr_break;
    spec.adhesion.work_of_adhesion = g.logu(0.01, 5.0);
    spec.adhesion.adhesive_distance = g.logu(1e-4, 1e-2);
    spec.adhesion.force_fraction = g.uni(0.0, 2.0);
    spec.adhesion.stiffness_fraction = g.uni(0.0, 1.0);
    spec.tangential_model = md.tangential;
    const PairParams p = make_pair_params(a, same ? a : b, spec);
    const double dt = g.logu(1e-7, 2e-5);
    const bool want_energy = g.coin(0.7);

    std::vector<ContactState> states(n);
    std::vector<ContactHistory> hist(n);
    std::vector<JkrConstants> jcs(n);
    Batch batch(n);
    for (size_t i = 0; i < n; ++i) {
        g.make(p, md, dt, g.coin(0.25), states[i], hist[i], jcs[i]);
        states[i].want_energy = want_energy;
        batch.put(i, states[i], hist[i]);
    }
    const bool with_jkr = md.adhesion == AdhesionModel::Jkr;
    simd::LawUniform u;
    u.pp = &p;
    u.dt = dt;
    u.gravity_magnitude = 9.81;
    u.want_energy = want_energy;
    batch.run(u, with_jkr);
    for (size_t i = 0; i < n; ++i) {
        ContactHistory h = hist[i];
        const ContactOutput o = evaluate_contact(p, states[i], h);
        const double ref[] = {o.force_i.x, o.force_i.y, o.force_i.z, o.torque_i.x, o.torque_i.y, o.torque_i.z,
                              o.torque_j.x, o.torque_j.y, o.torque_j.z, o.normal_force,
                              o.elastic_energy, o.damping_dissipated,
                              o.friction_dissipated, o.rolling_dissipated, o.adhesion_dissipated,
                              h.tangential_force.x, h.tangential_force.y, h.tangential_force.z, h.rolling_torque.x,
                              h.rolling_torque.y, h.rolling_torque.z, static_cast<double>(h.jkr_root),
                              h.tangential_stiffness_prev};
        const double got[] = {batch.fx[i], batch.fy[i], batch.fz[i], batch.tix[i], batch.tiy[i], batch.tiz[i],
                              batch.tjx[i], batch.tjy[i], batch.tjz[i], batch.fn[i], batch.el[i], batch.dd[i],
                              batch.fd[i], batch.rd[i], batch.ad[i],
                              batch.tx[i], batch.ty[i], batch.tz[i], batch.rx[i], batch.ry[i], batch.rz[i],
                              batch.root[i], batch.kp[i]};
        static const char* names[] = {"fx", "fy", "fz", "tix", "tiy", "tiz", "tjx", "tjy", "tjz", "fn", "elastic",
                                      "damping", "friction", "rolling", "adhesion", "ht.x", "ht.y", "ht.z",
                                      "hr.x", "hr.y", "hr.z", "jkr_root", "kt_prev"};
        for (size_t f = 0; f < sizeof ref / sizeof ref[0]; ++f)
            ASSERT_TRUE(same_bits(ref[f], got[f]))
                << target << ", " << describe(md) << ", state " << i << " (overlap " << states[i].overlap
                << ", flags " << hist[i].flags << "): " << names[f] << " scalar " << ref[f] << " lanes " << got[f];
        ASSERT_EQ(h.flags, batch.flags[i]) << target << ", " << describe(md) << ", state " << i << ": flags";
        ++c.states;
        if (h.flags & kSliding) ++c.sliding;
        else if (states[i].overlap > 0.0) ++c.sticking;
        if (h.flags & kRollingAtLimit) ++c.rolling_limit;
        if (h.flags & kAdhesionAttached) ++c.attached;
        if (o.adhesion_dissipated > 0.0) ++c.broken;
        if (states[i].overlap < 0.0 && o.normal_force != 0.0) ++c.gap;
        if (md.tangential == TangentialModel::MindlinRescale && h.tangential_stiffness_prev < hist[i].tangential_stiffness_prev &&
            h.tangential_stiffness_prev > 0.0)
            ++c.rescaled;
    }
}

std::vector<Model> all_models() {
    std::vector<Model> out;
    for (RollingModel r : {RollingModel::None, RollingModel::ModelA, RollingModel::ModelC, RollingModel::Yade})
        for (AdhesionModel a : {AdhesionModel::None, AdhesionModel::Jkr, AdhesionModel::Dmt, AdhesionModel::Constant,
                                AdhesionModel::Linear})
            for (DampingModel d : {DampingModel::Edem, DampingModel::Yade, DampingModel::Exact})
                for (bool td : {true, false})
                    for (int f = 0; f < 2; ++f) {
                        const JkrBreak jb = f == 0 ? JkrBreak::Displacement : JkrBreak::Force;
                        if (a != AdhesionModel::Jkr && f == 1) continue;
                        out.push_back({r, a, jb, d, td, 0.5, 0.5});
                        out.push_back({r, a, jb, d, td, 0.6, 0.35});  // static above dynamic
                        if (td) out.push_back({r, a, jb, d, td, 0.6, 0.35, TangentialModel::MindlinRescale});
                    }
    return out;
}

}  // namespace

TEST(SimdBitwise, LanesMatchScalarLawOnEveryTarget) {
    const std::vector<std::string> targets = simd::targets();
    ASSERT_FALSE(targets.empty());
    const std::vector<Model> models = all_models();
    for (const std::string& t : targets) {
        ASSERT_TRUE(simd::set_target(t)) << t;
        ASSERT_EQ(simd::target(), t);
        // the dispatch really runs that target: its vector width
        const size_t want = t == "AVX3" || t == "AVX3_DL" ? 8 : t == "AVX2" ? 4 : t == "SCALAR" ? 1 : 2;
        ASSERT_EQ(simd::lanes(), want) << t;
        Counts c;
        uint64_t seed = 12345;
        for (const Model& md : models) {
            check_model(md, t, seed++, 97, c);  // 97: not a multiple of any lane count (tails)
            if (HasFatalFailure()) break;
        }
        simd::set_target("best");
        if (HasFatalFailure()) return;
        // the states cover what they must: >= 1e4 per target, sticking and sliding, the rolling cap, JKR attached
        // and broken necks, forces across a gap
        EXPECT_GE(c.states, 10000) << t;
        EXPECT_GT(c.sliding, 1000) << t;
        EXPECT_GT(c.sticking, 1000) << t;
        EXPECT_GT(c.rolling_limit, 1000) << t;
        EXPECT_GT(c.attached, 500) << t;
        EXPECT_GT(c.broken, 50) << t;
        EXPECT_GT(c.gap, 200) << t;
        EXPECT_GT(c.rescaled, 1000) << t;  // mindlin_rescale states that unloaded (the stored force scaled)
        std::printf("[simd] %s: %ld states bitwise equal (sliding %ld, sticking %ld, rolling at limit %ld, JKR attached "
                    "%ld, broken %ld, across a gap %ld, mindlin_rescale unloading %ld)\n",
                    t.c_str(), c.states, c.sliding, c.sticking, c.rolling_limit, c.attached, c.broken, c.gap, c.rescaled);
    }
}

TEST(SimdBitwise, TargetsListedAndSelectable) {
    const std::vector<std::string> t = simd::targets();
    ASSERT_FALSE(t.empty());
    EXPECT_EQ(simd::target(), t.front());  // the best one by default
    EXPECT_FALSE(simd::set_target("NO_SUCH_TARGET"));
    EXPECT_EQ(simd::target(), t.front());
    // the portable fallback (Highway's SCALAR, 1 lane, or EMU128, 2 lanes) is always compiled in and runs
    const std::string last = t.back();
    EXPECT_TRUE(last == "SCALAR" || last == "EMU128") << last;
    ASSERT_TRUE(simd::set_target(last));
    EXPECT_EQ(simd::target(), last);
    EXPECT_EQ(simd::lanes(), last == "SCALAR" ? 1u : 2u);
    simd::set_target("best");
    EXPECT_EQ(simd::target(), t.front());
}
