// The engine's vectorised contact pass against its scalar reference pass: the same scenes stepped both
// ways must give the same bits (positions, velocities, spins, orientations, forces, torques, contact
// histories, energies), for every rolling and adhesion model, several materials, walls, 1 and 2 threads,
// both integrators, and on every SIMD target this CPU supports.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "yadeext/engine/engine.hpp"
#include "yadeext/engine/simd_contacts.hpp"

using namespace yadeext;
using namespace yadeext::engine;
namespace simd = yadeext::engine::simd;

namespace {

struct SceneSpec {
    contact::RollingModel rolling = contact::RollingModel::None;
    contact::AdhesionModel adhesion = contact::AdhesionModel::None;
    contact::DampingModel damping = contact::DampingModel::Edem;
    bool two_materials = false;
    int threads = 1;
    Integrator integrator = Integrator::Leapfrog;
    double spread = 0.3;  // initial velocities (m/s scale)
    contact::TangentialModel tangential = contact::TangentialModel::Mindlin;
};

std::string describe(const SceneSpec& s) {
    return "rolling " + std::to_string(int(s.rolling)) + " adhesion " + std::to_string(int(s.adhesion)) + " damping " +
           std::to_string(int(s.damping)) + (s.two_materials ? " two materials" : "") + " threads " +
           std::to_string(s.threads) + (s.integrator == Integrator::VelocityVerlet ? " verlet" : " leapfrog") +
           (s.tangential == contact::TangentialModel::MindlinRescale ? " mindlin_rescale" : "");
}

// A small heap: ~400 polydisperse spheres falling into an open box of triangles (with a tilted plane as a
// second wall), random spins, a second material on every third sphere.
void build(Engine& e, const SceneSpec& sp, uint64_t seed) {
    std::mt19937_64 rng(seed);
    auto uni = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
    const int m0 = e.add_material({"grain", 2600.0, 5e7, 0.3});
    const int m1 = sp.two_materials ? e.add_material({"ore", 4500.0, 1e8, 0.25}) : m0;
    const int mw = e.add_material({"steel", 7800.0, 2e9, 0.29});
    auto spec = [&](double mu) {
        contact::PairSpec p;
        p.restitution = 0.4;
        p.friction_static = mu;
        p.friction_dynamic = 0.8 * mu;
        p.damping_model = sp.damping;
        p.rolling_model = sp.rolling;
        p.rolling_friction = sp.rolling == contact::RollingModel::Yade ? 0.3 : 0.1;
        p.rolling_damping = 0.2;
        p.rolling_stiffness = 1e-3;
        p.adhesion.model = sp.adhesion;
        p.adhesion.work_of_adhesion = 0.2;
        p.adhesion.adhesive_distance = 1e-3;
        p.adhesion.force_fraction = 0.5;
        p.adhesion.stiffness_fraction = 0.2;
        p.tangential_model = sp.tangential;
        return p;
    };
    e.pairs.set_pair(m0, m0, spec(0.5));
    e.pairs.set_pair(m0, mw, spec(0.4));
    if (sp.two_materials) {
        contact::PairSpec s01 = spec(0.6);
        s01.adhesion.model = contact::AdhesionModel::None;  // mixed: an adhesive and a plain pair type
        e.pairs.set_pair(m0, m1, s01);
        e.pairs.set_pair(m1, m1, spec(0.3));
        e.pairs.set_pair(m1, mw, spec(0.5));
    }
    const double L = 0.06;
    std::vector<Vec3> v = {{0, 0, 0}, {L, 0, 0}, {L, L, 0}, {0, L, 0}, {0, 0, L}, {L, 0, L}, {L, L, L}, {0, L, L}};
    std::vector<std::array<int, 3>> t = {{0, 1, 2}, {0, 2, 3}, {0, 1, 5}, {0, 5, 4}, {1, 2, 6}, {1, 6, 5},
                                         {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
    e.add_mesh(v, t, mw);
    e.add_plane({0.0, 0.0, 0.0005}, {0.05, 0.02, 1.0}, mw);  // slightly tilted false floor near the floor
    // a dense lattice (neighbours touching or nearly: a few % overlap at most) with random velocities and spins
    const double r0 = 0.0022, a = 0.0045;
    int k = 0;
    for (int iz = 0; iz < 7; ++iz)
        for (int iy = 0; iy < 8; ++iy)
            for (int ix = 0; ix < 8; ++ix, ++k) {
                const Vec3 x{0.004 + ix * a + uni(-5e-5, 5e-5), 0.004 + iy * a + uni(-5e-5, 5e-5),
                             0.0026 + iz * a + uni(-5e-5, 5e-5)};
                const double r = r0 * uni(0.95, 1.05);
                const Vec3 vel{uni(-0.3, 0.3) * sp.spread, uni(-0.3, 0.3) * sp.spread, uni(-0.5, 0.1) * sp.spread};
                const Vec3 w{uni(-20, 20), uni(-20, 20), uni(-20, 20)};
                e.add_sphere(x, r, (k % 3 == 2) ? m1 : m0, vel, w);
            }
    e.set_blocked(5, 7u);    // a few constrained spheres (constraint work)
    e.set_blocked(17, 56u);
    e.gravity = {0.0, 0.0, -9.81};
    e.dt = 0.15 * e.rayleigh_time();
    e.max_overlap_fraction = 0.5;  // a falling heap of soft spheres (not a physics test)
    e.threads = sp.threads;
    e.integrator = sp.integrator;
}

bool same(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool same(const Vec3& a, const Vec3& b) { return same(a.x, b.x) && same(a.y, b.y) && same(a.z, b.z); }

void expect_same(const Engine& a, const Engine& b, const std::string& what) {
    ASSERT_EQ(a.pos.size(), b.pos.size());
    for (size_t i = 0; i < a.pos.size(); ++i) {
        ASSERT_TRUE(same(a.pos[i], b.pos[i])) << what << ": position of sphere " << i;
        ASSERT_TRUE(same(a.vel[i], b.vel[i])) << what << ": velocity of sphere " << i;
        ASSERT_TRUE(same(a.angvel[i], b.angvel[i])) << what << ": spin of sphere " << i;
        ASSERT_TRUE(same(a.force[i], b.force[i])) << what << ": force on sphere " << i;
        ASSERT_TRUE(same(a.torque[i], b.torque[i])) << what << ": torque on sphere " << i;
        for (int c = 0; c < 4; ++c) ASSERT_TRUE(same(a.orientation[i][c], b.orientation[i][c])) << what << ": orientation " << i;
    }
    const auto ca = a.sphere_contacts(), cb = b.sphere_contacts();
    ASSERT_EQ(ca.size(), cb.size()) << what << ": contact count";
    for (size_t c = 0; c < ca.size(); ++c) {
        ASSERT_EQ(ca[c].i, cb[c].i) << what;
        ASSERT_EQ(ca[c].j, cb[c].j) << what;
        ASSERT_TRUE(same(ca[c].force_on_i, cb[c].force_on_i)) << what << ": contact " << c;
        ASSERT_TRUE(same(ca[c].normal, cb[c].normal) && same(ca[c].overlap, cb[c].overlap) &&
                    same(ca[c].normal_force, cb[c].normal_force))
            << what << ": contact record " << c;
        ASSERT_TRUE(same(ca[c].history.tangential_force, cb[c].history.tangential_force) &&
                    same(ca[c].history.rolling_torque, cb[c].history.rolling_torque) &&
                    ca[c].history.flags == cb[c].history.flags && ca[c].history.jkr_root == cb[c].history.jkr_root &&
                    same(ca[c].history.tangential_stiffness_prev, cb[c].history.tangential_stiffness_prev))
            << what << ": contact history " << c;
    }
    const EnergyTotals& ea = a.energy;
    const EnergyTotals& eb = b.energy;
    for (auto p : {&EnergyTotals::kinetic, &EnergyTotals::potential, &EnergyTotals::elastic,
                   &EnergyTotals::damping_dissipated, &EnergyTotals::friction_dissipated,
                   &EnergyTotals::rolling_dissipated, &EnergyTotals::adhesion_dissipated, &EnergyTotals::wall_work,
                   &EnergyTotals::constraint_work})
        ASSERT_TRUE(same(ea.*p, eb.*p)) << what << ": energy";
}

void run_pair(const SceneSpec& sp, long steps, uint64_t seed) {
    Engine s, v;
    build(s, sp, seed);
    build(v, sp, seed);
    s.vectorized = false;
    v.vectorized = true;
    // in chunks (every chunk ends on an energy pass)
    size_t seen_pairs = 0, seen_walls = 0;
    for (long done = 0; done < steps; done += 50) {
        s.step(50);
        v.step(50);
        expect_same(s, v, describe(sp) + ", step " + std::to_string(s.steps_done));
        if (::testing::Test::HasFatalFailure()) return;
        seen_pairs += v.sphere_contacts().size();
        seen_walls += v.wall_contacts().size();
    }
    // the spheres collide with each other and the walls all along (the comparison is not vacuous)
    EXPECT_GT(seen_pairs, static_cast<size_t>(steps)) << describe(sp);
    EXPECT_GT(seen_walls, static_cast<size_t>(steps / 10)) << describe(sp);
}

}  // namespace

TEST(EngineVectorPath, HeapsBitwiseEqualToScalarPassForEveryModel) {
    long contacts = 0;
    for (contact::RollingModel r : {contact::RollingModel::None, contact::RollingModel::ModelA,
                                    contact::RollingModel::ModelC, contact::RollingModel::Yade})
        for (contact::AdhesionModel a : {contact::AdhesionModel::None, contact::AdhesionModel::Jkr,
                                         contact::AdhesionModel::Dmt, contact::AdhesionModel::Constant,
                                         contact::AdhesionModel::Linear}) {
            SceneSpec sp;
            sp.rolling = r;
            sp.adhesion = a;
            sp.damping = a == contact::AdhesionModel::Dmt ? contact::DampingModel::Yade : contact::DampingModel::Exact;
            run_pair(sp, 400, 7);
            if (HasFatalFailure()) return;
        }
    (void)contacts;
}

// Tangential model mindlin_rescale (the stored force scaled on unloading): the lanes and the scalar pass agree
// for the plain and the adhesive laws, on pairs and walls (the wall contacts take the SoA path).
TEST(EngineVectorPath, MindlinRescaleBitwiseEqualToScalarPass) {
    for (contact::AdhesionModel a : {contact::AdhesionModel::None, contact::AdhesionModel::Jkr, contact::AdhesionModel::Dmt,
                                     contact::AdhesionModel::Linear})
        for (int threads : {1, 2}) {
            SceneSpec sp;
            sp.tangential = contact::TangentialModel::MindlinRescale;
            sp.adhesion = a;
            sp.rolling = contact::RollingModel::ModelC;
            sp.two_materials = a == contact::AdhesionModel::None;
            sp.threads = threads;
            sp.damping = a == contact::AdhesionModel::Dmt ? contact::DampingModel::Yade : contact::DampingModel::Exact;
            run_pair(sp, 300, 13);
            if (HasFatalFailure()) return;
        }
}

TEST(EngineVectorPath, MixedMaterialsThreadsAndIntegrators) {
    for (int threads : {1, 2})
        for (Integrator in : {Integrator::Leapfrog, Integrator::VelocityVerlet})
            for (contact::AdhesionModel a : {contact::AdhesionModel::None, contact::AdhesionModel::Jkr,
                                             contact::AdhesionModel::Constant}) {
                SceneSpec sp;
                sp.two_materials = true;
                sp.threads = threads;
                sp.integrator = in;
                sp.adhesion = a;
                sp.rolling = contact::RollingModel::ModelC;
                run_pair(sp, 300, 11);
                if (HasFatalFailure()) return;
            }
}

TEST(EngineVectorPath, EveryTargetAndPathSwitches) {
    for (const std::string& t : simd::targets()) {
        ASSERT_TRUE(simd::set_target(t));
        SceneSpec sp;
        sp.rolling = contact::RollingModel::Yade;
        sp.adhesion = contact::AdhesionModel::Jkr;
        Engine s, v;
        build(s, sp, 3);
        build(v, sp, 3);
        s.vectorized = false;
        for (int chunk = 0; chunk < 6; ++chunk) {
            v.vectorized = chunk % 2 == 0;  // switching paths between steps keeps the bits
            s.step(40);
            v.step(40);
            expect_same(s, v, "target " + t + ", chunk " + std::to_string(chunk));
            if (HasFatalFailure()) break;
        }
        simd::set_target("best");
        if (HasFatalFailure()) return;
    }
}

TEST(EngineVectorPath, OverlapGuardReportsTheSamePair) {
    for (bool vec : {false, true}) {
        Engine e;
        SceneSpec sp;
        sp.spread = 40.0;  // violent: the overlap guard trips
        build(e, sp, 5);
        e.dt = 0.9 * e.rayleigh_time();
        e.max_overlap_fraction = 0.05;
        e.vectorized = vec;
        std::string msg;
        try {
            e.step(2000);
        } catch (const PhysicsError& ex) {
            msg = ex.what();
        }
        static std::string first;
        if (!vec) first = msg;
        else EXPECT_EQ(msg, first);
        EXPECT_NE(msg.find("overlap"), std::string::npos) << msg;
    }
}

TEST(EngineSpatialSort, RenumbersEverythingAndKeepsThePhysics) {
    SceneSpec sp;
    sp.rolling = contact::RollingModel::ModelC;
    Engine a, b;
    build(a, sp, 13);
    build(b, sp, 13);
    a.step(150);
    b.step(150);
    // shuffle b's numbering into Morton order mid-run (histories and wall slots carried along)
    const std::vector<int> order = b.spatial_sort();
    ASSERT_EQ(order.size(), a.pos.size());
    std::vector<int> seen(order.size(), 0);
    for (int o : order) ++seen[o];
    for (int c : seen) ASSERT_EQ(c, 1);
    bool moved = false;
    for (size_t q = 0; q < order.size(); ++q) moved = moved || order[q] != static_cast<int>(q);
    EXPECT_TRUE(moved);
    for (size_t q = 0; q < order.size(); ++q) {
        ASSERT_TRUE(same(b.pos[q], a.pos[order[q]]));
        ASSERT_EQ(b.radius[q], a.radius[order[q]]);
        ASSERT_EQ(b.material[q], a.material[order[q]]);
        ASSERT_EQ(b.blocked[q], a.blocked[order[q]]);
    }
    a.step(30);
    b.step(30);
    // the same physics: the per-sphere sums run in another order, so only the last bits may differ
    double dmax = 0.0, scale = 0.0;
    for (size_t q = 0; q < order.size(); ++q) {
        dmax = std::max(dmax, norm(b.pos[q] - a.pos[order[q]]));
        scale = std::max(scale, norm(a.vel[order[q]]) * a.dt);
    }
    EXPECT_LT(dmax, 1e-9 * scale * 30 + 1e-15) << "positions after re-ordering";
    // contact histories were carried (not restarted): the tangential springs agree
    const auto ca = a.sphere_contacts(), cb = b.sphere_contacts();
    ASSERT_EQ(ca.size(), cb.size());
    std::vector<int> new_of(order.size());
    for (size_t q = 0; q < order.size(); ++q) new_of[order[q]] = static_cast<int>(q);
    size_t matched = 0;
    double tmax = 0.0, tscale = 0.0;
    for (const auto& x : ca) {
        const int i = std::min(new_of[x.i], new_of[x.j]), j = std::max(new_of[x.i], new_of[x.j]);
        for (const auto& y : cb)
            if (y.i == i && y.j == j) {
                const double sign = new_of[x.i] == i ? 1.0 : -1.0;  // the pair's direction may flip
                tmax = std::max(tmax, norm(y.history.tangential_force - sign * x.history.tangential_force));
                tscale = std::max(tscale, norm(x.history.tangential_force));
                ++matched;
                break;
            }
    }
    EXPECT_EQ(matched, ca.size());
    EXPECT_LT(tmax, 1e-6 * tscale + 1e-18);
    EXPECT_GT(tscale, 0.0);
}
