// Vectorised contact pass (Google Highway, runtime dispatch: one binary, the best SIMD target of the CPU).
//
// The contact law of contact_law.hpp evaluated on SIMD lanes, one contact per lane, with the scalar kernels'
// operations in the scalar kernels' order (no fused multiply-add: the build uses -ffp-contract=off; only
// + - * / and sqrt, each IEEE-rounded), so every lane gives the bits the scalar kernel gives, on every target
// (AVX-512, AVX2, SSE4, the portable EMU128). Branches of the scalar kernels become masks: both sides are
// computed and the lane takes the side the scalar code would have taken. Where a lane needs what the lanes
// cannot do cheaply (a cold JKR solve, a model the vector kernels do not cover) the lane is finished by the
// scalar kernel itself.
//
// Two entry points:
//   * evaluate_soa: contact states in structure-of-arrays form (walls, tests) -> law outputs. Used by the
//     engine's wall contacts and by the GoogleTest that compares the lanes with evaluate_contact bit for bit.
//   * PairPass: the engine's sphere-sphere pass over a block of neighbour-list entries: the cut-off test
//     (narrow phase) and the law with its inputs gathered from the engine's arrays, outputs written in
//     "slot" order (the evaluated entries of a block, compacted), histories double-buffered by slot.
//
// No engine dependency: plain pointers in, plain pointers out.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "../contact/contact_law.hpp"
#include "../contact/vec3.hpp"

namespace yadeext::engine::simd {

// How a material pair's law is evaluated on the lanes.
enum class LawKind : int {
    Hertz = 0,     // plain Hertz-Mindlin (evaluate_hertz_contact)
    Jkr = 1,       // JKR with cached per-contact constants (evaluate_adhesive_contact, jkr_normal_cached)
    Dmt = 2,       // DMT (evaluate_adhesive_contact, dmt_normal)
    Distance = 3,  // adhesive distance, touching (evaluate_distance_contact) / across the gap (attraction only)
    Scalar = 4,    // not on the lanes: each contact through evaluate_contact (JKR without constants, w <= 0)
};
LawKind law_kind(const contact::PairParams& pp, bool jkr_constants);

// Per batch (one material pair): the pair's parameters and the pass's scalars.
struct LawUniform {
    const contact::PairParams* pp = nullptr;
    double dt = 0.0;
    double gravity_magnitude = 9.81;
    bool want_energy = true;
};

// Contact histories in structure-of-arrays form (ContactHistory field by field; flags widened to 64 bits and
// the float JKR root held in a double, exactly). Every pointer is required.
struct HistSoA {
    double *tx = nullptr, *ty = nullptr, *tz = nullptr;  // tangential_force
    double *rx = nullptr, *ry = nullptr, *rz = nullptr;  // rolling_torque
    uint64_t* flags = nullptr;
    double* root = nullptr;  // jkr_root (a float value)
    double* kprev = nullptr;  // tangential_stiffness_prev, N/m
};

// Contact states (ContactState field by field), for evaluate_soa.
struct StateSoA {
    const double *nx, *ny, *nz, *overlap, *vx, *vy, *vz, *wix, *wiy, *wiz, *wjx, *wjy, *wjz;
    const double *lever_i, *lever_j, *radius, *mass, *inv_inertia_i, *inv_inertia_j, *rolling_inertia, *mean_radius,
        *reference_mass;
    const contact::JkrConstants* jkr;  // per contact (LawKind::Jkr), else null
};

// Law outputs (ContactOutput field by field).
struct OutSoA {
    double *fx, *fy, *fz, *tix, *tiy, *tiz, *tjx, *tjy, *tjz, *fn;
    double *el, *dd, *fd, *rd, *ad;  // elastic (0 unless want_energy), damping, friction, rolling, adhesion
};

// evaluate_contact for n contacts (any n; the kind from law_kind(*u.pp, s.jkr != null)); hin -> hout may alias.
void evaluate_soa(const LawUniform& u, size_t n, const StateSoA& s, const HistSoA& hin, const HistSoA& hout,
                  const OutSoA& o);

// ------------------------------------------------------------------------------------------------------
// The engine's sphere-sphere pass.

// The pass reads the spheres from a packed copy the engine refreshes each pass, three rows of four doubles
// per sphere (row loads and in-register transposes: no hardware gathers, which are slow on many CPUs),
//   x y z r | vx vy vz inv_inertia | wx wy wz roll2     (inv_inertia 0 when rotation is blocked; roll2 = 1.4 m r^2)
constexpr int kSphStride = 12;
// Per-entry constants (the engine's PairConst: radius, mass, cut2, reference_mass), a row of four doubles.
constexpr int kPcStride = 4;

struct PairPass {
    const double* sph;      // packed sphere rows (kSphStride doubles per sphere)
    const uint64_t* ij;     // per entry: i | (uint64_t)j << 32
    const double* cut2;     // per entry: squared interaction cut-off; null: (r_i + r_j)^2 (no adhesive pair)
    const double* pc;       // PairConst rows (kPcStride doubles per entry)
    const contact::JkrConstants* jkr;  // per entry (JKR scenes), else null
    contact::ContactHistory* hist;     // per entry, read and updated in place
    const int32_t* slot_prev;  // per entry: its slot in the last pass (0: not evaluated, so its history is zero)
    // outputs by slot (the evaluated entries of a block, compacted; slot 0 is all-zero and never written),
    // read by the gather through the engine's slot of each entry; normal, overlap, fn (export records) are
    // written on energy passes only (want_energy)
    Vec3 *f, *ti, *tj;
    Vec3* normal;
    double *overlap, *fn;
};

// Narrow phase of entries [k0, k1): the entries to evaluate (the scalar loop's test: !(dist2 >= cut2), or a
// JKR neck still attached) as keys k, in k order, into eval; returns their count. An entry evaluated in the
// last pass and not now gets its history cleared (the scalar loop's "left contact"). with_attached: also
// test the attached flag (JKR). split_gap (adhesive-distance scenes with one material pair): the evaluated
// entries are also split by !(overlap > 0) into gap and touch (both k order), *n_gap receives the gap count
// (the touch count is the rest). The output arrays need k1 - k0 + lanes().
size_t narrow(const PairPass& p, size_t k0, size_t k1, bool with_attached, uint64_t* eval, bool split_gap,
              uint64_t* touch, uint64_t* gap, size_t* n_gap);

// The law for n evaluated keys (one material pair), slots slot0 .. slot0 + n - 1 in key order: outputs
// written by slot, histories in place, energies into e_*[b] (b = 0 .. n-1; el only with want_energy, ad only for JKR).
// kind Distance with gap = true: the attraction across the gap only (the engine's near_gap_pair).
// Returns the lowest entry k whose overlap exceeds overlap_limit x the smaller radius, or -1.
struct BlockEnergy { double *el, *dd, *fd, *rd, *ad; };
long law_pairs(const LawUniform& u, LawKind kind, bool gap, const PairPass& p, const uint64_t* keys, size_t n,
               int32_t slot0, const BlockEnergy& e, double overlap_limit);

// ------------------------------------------------------------------------------------------------------
// The sweep's kick and drift (src/simd_advance.cpp): Engine::kick_terms and drift_terms (no diagnostics) on the
// lanes, the same operations per sphere.
struct AdvanceArrays {
    const Vec3 *force, *torque;
    Vec3 *pos, *vel, *angvel;
    double* orientation;  // four doubles (w, x, y, z) per sphere
    const double *inv_mass, *inv_inertia;
    const Vec3* pos_at_build;  // null: no displacement wanted
    Vec3 gravity;
    double h, dt;  // kick step, drift step
};
// Spheres [i0, i0 + n), none with a blocked DOF: v += h (inv_mass F + g), w += h inv_inertia T, x += dt v, the
// quaternion rotated as rotate_quaternion does; with pos_at_build, d2[0 .. n) = |x - x_build|^2.
void advance(const AdvanceArrays& a, size_t i0, size_t n, double* d2);

// ------------------------------------------------------------------------------------------------------
// Targets (runtime dispatch).

size_t lanes();                         // doubles per vector on the chosen target
std::string target();                   // the chosen target's name (e.g. "AVX3", "AVX2", "SSE4", "EMU128")
std::vector<std::string> targets();     // targets compiled in and supported by this CPU, best first
// Restrict the dispatch to one target by name ("" or "best": the best supported); false if unknown or not
// supported here. Global (all engines of the process); not thread-safe against a running pass.
bool set_target(const std::string& name);

}  // namespace yadeext::engine::simd
