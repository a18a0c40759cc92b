// Composition of the contact sub-models into one law: Hertz normal + viscous damping + Mindlin tangential
// spring + Coulomb (static/dynamic) + rolling resistance. Stateless: parameters in, the contact's
// history passed explicitly and updated in place. No engine dependency.
//
// Sign conventions: the unit normal n points from body j to body i; overlap > 0 in contact;
// rel_velocity is the velocity of i's contact point relative to j's; the output force acts on i
// (j receives its opposite); torques are about each body's centre.
#pragma once
#include "adhesion.hpp"
#include "damping.hpp"
#include "friction.hpp"
#include "hertz.hpp"
#include "rolling.hpp"
#include "tangential.hpp"
#include "vec3.hpp"

namespace yadeext::contact {

struct PairParams {
    HertzParams hertz;
    MindlinParams mindlin;
    DampingParams normal_damping;
    DampingParams tangential_damping;  // factor 0 disables tangential damping
    FrictionParams friction;
    RollingParams rolling;
    AdhesionParams adhesion;  // model None: the plain Hertz path below, unchanged
    // derived pair constants (set by make_pair_params)
    double tangential_stiffness_ratio = 0.0;  // S_t/S_n = 4 G*/E*
    double tangential_damping_ratio = 0.0;    // c_t/c_n = (f_t/f_n) sqrt(S_t/S_n)
};

enum HistoryFlags : unsigned { kSliding = 1u, kRollingAtLimit = 2u };  // kAdhesionAttached = 4u (adhesion.hpp)

// One cache line (64 bytes, aligned): the vectorised pass (engine/simd_contacts.hpp) reads and writes it as
// two rows of four doubles, (tangential_force, rolling_torque.x) and (rolling_torque.y, .z, flags|jkr_root,
// tangential_stiffness_prev).
struct alignas(64) ContactHistory {
    Vec3 tangential_force{};  // elastic tangential force on i, N
    Vec3 rolling_torque{};    // model C spring torque on i, N m
    unsigned flags = 0;
    float jkr_root = 0.0f;    // JKR: v = sqrt(a/a_c) - 1 of the last step, the start of the next solve (0: none)
    // tangential model mindlin_rescale: S_t of the last step, N/m (tangential.hpp); 0 for a fresh contact and
    // always 0 under the default model "mindlin" (which neither reads nor writes it)
    double tangential_stiffness_prev = 0.0;
};
static_assert(sizeof(ContactHistory) == 64, "ContactHistory is one cache line");

struct ContactState {
    Vec3 normal{};
    double overlap = 0.0;
    Vec3 rel_velocity{};
    Vec3 omega_i{}, omega_j{};
    double lever_i = 0.0, lever_j = 0.0;
    double effective_radius = 0.0;
    double effective_mass = 0.0;
    double inv_inertia_i = 0.0, inv_inertia_j = 0.0;
    double rolling_inertia = 0.0;
    double mean_radius = 0.0;  // R_mean, m (rolling model yade): (r_i + r_j)/2; wall (1e8 + 1) r/2 (rolling.hpp)
    double dt = 0.0;
    double reference_mass = 0.0;     // kg, constant adhesive-distance model (adhesion_reference_mass)
    double gravity_magnitude = 9.81; // m/s^2, constant adhesive-distance model
    const JkrConstants* jkr = nullptr;  // JKR: the pair's cached constants (jkr_constants), or null: computed here
    bool want_energy = true;  // false: elastic_energy is left at 0 (the dissipated energies are always computed)
};

struct ContactOutput {
    Vec3 force_i{};
    Vec3 torque_i{}, torque_j{};
    double normal_force = 0.0;     // N (< 0 only for unclipped damping just before separation)
    double elastic_energy = 0.0;   // stored, J (0 unless ContactState::want_energy)
    double damping_dissipated = 0.0, friction_dissipated = 0.0, rolling_dissipated = 0.0;  // J this step
    double adhesion_dissipated = 0.0;  // J this step: energy freed when a JKR neck breaks
};

// Tangential spring, Coulomb limit (load N), tangential damping, torques and rolling resistance, shared by
// the plain and the adhesive paths. S_n: the normal stiffness used for damping and S_t = ratio S_n.
YE_HD inline void tangential_and_rolling(const PairParams& p, const ContactState& s, ContactHistory& h, double vn,
                                         double normal_stiffness, double cn, double coulomb_load, double fn,
                                         double rolling_secant, ContactOutput& out) {
    const Vec3& n = s.normal;
    const Vec3 vt = s.rel_velocity - vn * n;
    const double kt = p.tangential_stiffness_ratio * normal_stiffness;
    Vec3 old_force = rotate_into_tangent_plane(h.tangential_force, n);
    if (p.mindlin.model == TangentialModel::MindlinRescale)
        old_force = mindlin_rescale(old_force, kt, h.tangential_stiffness_prev);
    const Vec3 trial = old_force - (kt * s.dt) * vt;
    const FrictionResult fr = coulomb_limit(p.friction, trial, old_force, coulomb_load, (h.flags & kSliding) != 0u, kt);
    h.tangential_force = fr.elastic_force;
    h.flags = fr.sliding ? (h.flags | kSliding) : (h.flags & ~kSliding);
    Vec3 ft = fr.elastic_force;
    if (!fr.sliding && p.tangential_damping.factor > 0.0) {
        const double ct = cn * p.tangential_damping_ratio;
        ft -= ct * vt;
        const double cap = p.friction.static_coefficient * (coulomb_load > 0.0 ? coulomb_load : 0.0);
        const double f2 = norm2(ft);
        // elastic + viscous may not exceed the static limit either (as EDEM and LAMMPS cap the total);
        // YADE's Mindlin law checks only the elastic part, so the yade (parity) mapping does the same
        if (!p.normal_damping.yade_style && f2 > cap * cap) ft = (cap / std::sqrt(f2)) * ft;
        out.damping_dissipated -= dot(ft - fr.elastic_force, vt) * s.dt;
    }
    out.friction_dissipated = fr.dissipated;
    out.force_i = fn * n + ft;
    const Vec3 nxft = cross(n, ft);
    out.torque_i = (-s.lever_i) * nxft;
    out.torque_j = (-s.lever_j) * nxft;
    if (p.rolling.model != RollingModel::None) {
        RollingInput ri;
        ri.omega_i = s.omega_i;
        ri.omega_j = s.omega_j;
        ri.tangential_torque_i = out.torque_i;
        ri.tangential_torque_j = out.torque_j;
        ri.normal = n;
        // model yade: YADE's |phys.normalForce| (after damping), not the Coulomb load
        ri.normal_force = p.rolling.model == RollingModel::Yade ? std::fabs(fn) : (coulomb_load > 0.0 ? coulomb_load : 0.0);
        ri.secant_stiffness = rolling_secant;
        ri.lever_i = s.lever_i;
        ri.lever_j = s.lever_j;
        ri.effective_radius = s.effective_radius;
        ri.inv_inertia_i = s.inv_inertia_i;
        ri.inv_inertia_j = s.inv_inertia_j;
        ri.rolling_inertia = s.rolling_inertia;
        ri.dt = s.dt;
        ri.mean_radius = s.mean_radius;
        bool at_limit = (h.flags & kRollingAtLimit) != 0u;
        const RollingResult rr = rolling_resistance(p.rolling, ri, h.rolling_torque, at_limit);
        h.flags = at_limit ? (h.flags | kRollingAtLimit) : (h.flags & ~kRollingAtLimit);
        out.torque_i += rr.torque_i;
        out.torque_j += rr.torque_j;
        out.rolling_dissipated = rr.dissipated;
        out.elastic_energy += rr.stored_energy;
    }
    if (s.want_energy && kt > 0.0) out.elastic_energy += norm2(h.tangential_force) / (2.0 * kt);
}

// Adhesive normal models (JKR, DMT, adhesive distance) on the same tangential/rolling parts.
//  - damping acts only while touching, with S = the model's damping stiffness (2E*a for JKR);
//  - damping never adds tension beyond the elastic force (generalises the no-attraction clip);
//    with the yade damping model and DMT, YADE's own cap of the viscous part is used instead;
//  - the Coulomb and rolling limits use the model's load (Thornton |F_ne + 2F_c| for JKR, YADE's
//    F_ad + |F_n| for DMT, the repulsive part only for adhesive distance);
//  - a pair that is not touching carries the normal (adhesive) force only; its springs are reset.
YE_HD inline ContactOutput evaluate_adhesive_contact(const PairParams& p, const ContactState& s, ContactHistory& h) {
    ContactOutput out;
    bool attached = (h.flags & kAdhesionAttached) != 0u;
    const AdhesiveNormal an = s.jkr && p.adhesion.model == AdhesionModel::Jkr && p.adhesion.work_of_adhesion > 0.0
                                  ? jkr_normal_cached(p.adhesion, *s.jkr, p.hertz.effective_modulus, s.overlap, attached,
                                                      h.jkr_root, s.want_energy)
                                  : adhesive_normal(p.adhesion, p.hertz, s.effective_radius, s.overlap, s.reference_mass,
                                                    s.gravity_magnitude, attached);
    h.flags = attached ? (h.flags | kAdhesionAttached) : (h.flags & ~kAdhesionAttached);
    out.adhesion_dissipated = an.released;
    if (!an.interacting) {
        h = ContactHistory{};
        return out;
    }
    const Vec3& n = s.normal;
    const double vn = dot(s.rel_velocity, n);
    const double overlap_rate = -vn;
    double fn = an.force;
    double cn = 0.0;
    if (an.touching) {
        cn = damping_coefficient(p.normal_damping, an.damping_stiffness, s.effective_mass);
        const double viscous = cn * overlap_rate;
        if (p.adhesion.model == AdhesionModel::Dmt && p.normal_damping.yade_style) {
            fn = dmt_damped_normal_yade(an.force, viscous, an.pulloff_force);
        } else {
            fn = an.force + viscous;
            const double floor = an.force < 0.0 ? an.force : 0.0;
            if (fn < floor) fn = floor;
        }
        out.damping_dissipated = (fn - an.force) * overlap_rate * s.dt;
    }
    out.normal_force = fn;
    if (!an.touching) {
        h.tangential_force = Vec3{0.0, 0.0, 0.0};
        h.rolling_torque = Vec3{0.0, 0.0, 0.0};
        h.tangential_stiffness_prev = 0.0;  // no contact area: the next touch starts a fresh spring
        h.flags &= ~(kSliding | kRollingAtLimit);
        out.force_i = fn * n;
    } else {
        const double load = adhesive_coulomb_load(p.adhesion, an, fn);
        tangential_and_rolling(p, s, h, vn, an.damping_stiffness, cn, load, fn, (2.0 / 3.0) * an.damping_stiffness, out);
    }
    if (s.want_energy) out.elastic_energy += an.energy;
    return out;
}

// evaluate_adhesive_contact for an adhesive-distance model (Constant, Linear) on a touching pair (overlap > 0),
// written out: the same operations in the same order (so the same bits), without the model dispatch and the
// fields of AdhesiveNormal it does not need.
YE_HD inline ContactOutput evaluate_distance_contact(const PairParams& p, const ContactState& s, ContactHistory& h) {
    ContactOutput out;
    const HertzResult el = hertz_normal(p.hertz, s.effective_radius, s.overlap);
    double fa, ua;
    if (p.adhesion.model == AdhesionModel::Constant) {
        fa = constant_adhesion_force(p.adhesion, s.overlap, s.reference_mass, s.gravity_magnitude);
        ua = -fa * (p.adhesion.adhesive_distance + s.overlap);
    } else {
        const double kref = linear_adhesion_reference_stiffness(p.hertz.effective_modulus, s.effective_radius,
                                                                p.adhesion.adhesive_distance);
        fa = linear_adhesion_force(p.adhesion, s.overlap, kref);
        ua = linear_adhesion_energy(p.adhesion, s.overlap, kref);
    }
    const double force = el.force - fa;
    h.flags &= ~kAdhesionAttached;
    const Vec3& n = s.normal;
    const double vn = dot(s.rel_velocity, n);
    const double overlap_rate = -vn;
    const double cn = damping_coefficient(p.normal_damping, el.stiffness, s.effective_mass);
    double fn = force + cn * overlap_rate;
    const double floor = force < 0.0 ? force : 0.0;
    if (fn < floor) fn = floor;
    out.damping_dissipated = (fn - force) * overlap_rate * s.dt;
    out.normal_force = fn;
    tangential_and_rolling(p, s, h, vn, el.stiffness, cn, distance_coulomb_load(el.force), fn, (2.0 / 3.0) * el.stiffness,
                           out);
    if (s.want_energy) out.elastic_energy += el.energy + ua;
    return out;
}

YE_HD inline ContactOutput evaluate_hertz_contact(const PairParams& p, const ContactState& s, ContactHistory& h) {
    ContactOutput out;
    const HertzResult el = hertz_normal(p.hertz, s.effective_radius, s.overlap);
    const double vn = dot(s.rel_velocity, s.normal);  // < 0 approaching
    const double overlap_rate = -vn;
    const double cn = damping_coefficient(p.normal_damping, el.stiffness, s.effective_mass);
    double fn = el.force + cn * overlap_rate;
    if (fn < 0.0 && p.normal_damping.clip_attraction) fn = 0.0;  // no tensile force from damping
    const double fdamp = fn - el.force;
    out.damping_dissipated = fdamp * overlap_rate * s.dt;
    out.normal_force = fn;
    // S_t / S_n = 4 G*/E* is a pair constant: S_t = ratio * S_n avoids a second square root
    const double secant = s.overlap > 0.0 ? el.force / s.overlap : 0.0;
    tangential_and_rolling(p, s, h, vn, el.stiffness, cn, fn, fn, secant, out);
    if (s.want_energy) out.elastic_energy += el.energy;
    return out;
}

// The contact law: plain Hertz-Mindlin unless the pair has an adhesion model.
YE_HD inline ContactOutput evaluate_contact(const PairParams& p, const ContactState& s, ContactHistory& h) {
    if (p.adhesion.model != AdhesionModel::None) return evaluate_adhesive_contact(p, s, h);
    return evaluate_hertz_contact(p, s, h);
}

// evaluate_contact, with the written-out path for touching adhesive-distance pairs (the same result; the
// engine uses it where such pairs exist: inlined into a contact loop it costs the other models a little)
YE_HD inline ContactOutput evaluate_contact_distance_fast(const PairParams& p, const ContactState& s, ContactHistory& h) {
    if (is_distance_model(p.adhesion.model) && s.overlap > 0.0) return evaluate_distance_contact(p, s, h);
    return evaluate_contact(p, s, h);
}

}  // namespace yadeext::contact
