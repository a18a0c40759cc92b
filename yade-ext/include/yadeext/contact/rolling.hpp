// Rolling resistance. omega_r = tangential part of (omega_i - omega_j), the relative rolling velocity.
//
// Model A (constant directional torque; EDEM "type A", Zhou et al. 1999):
//   M_i = -mu_r F_n R_i omega_r/|omega_r|,  M_j = +mu_r F_n R_j omega_r/|omega_r|
//   R_i, R_j are the lever arms (centre to contact point). A torque that is constant in magnitude
//   overshoots omega_r = 0 within one step and makes a resting sphere chatter or creep; here the
//   direction and cap use the rolling velocity predicted at the end of the step from this contact's
//   tangential-force torque (omega + I^-1 T_t dt), and the magnitude is capped at the value that
//   brings that prediction to zero, which lets a sphere rest below the rolling threshold.
//   Approximate: torques from other contacts on the same sphere are not in the prediction.
//
// Model C (elastic-plastic spring-dashpot, EPSD; Ai et al. 2011, Powder Technol. 206:269):
//   k_r = 2.25 k_n mu_r^2 R*^2, k_n = F_n,el/delta the secant normal stiffness (as LIGGGHTS' epsd)
//   M_spring(t+dt) = rotate(M_spring(t)) - k_r omega_r dt,  |M_spring| <= mu_r R* F_n (plastic limit)
//   M_damp = -eta_r 2 sqrt(I_r k_r) omega_r while the spring is below the limit, 0 at the limit
//   I_r = 1 / (1/(I_i + m_i r_i^2) + 1/(I_j + m_j r_j^2)) = 1 / (1/(1.4 m_i r_i^2) + ...), r the sphere radius
//   (as LIGGGHTS' epsd; the engine passes it in)
//   The torque M = M_spring + M_damp acts on i, -M on j.
//
// Model "yade" (YADE 2023.02a Law2_ScGeom_MindlinPhys_Mindlin(includeMoment=True) with
// Ip2_FrictMat_FrictMat_MindlinPhys(krot, eta); ktwist = 0, YADE's default):
//   k_r = constant [N m/rad] (the pair's rolling_stiffness; YADE's krot), no rolling damping
//   M(t+dt) = rotate(M(t)) - k_r omega_r dt  (omega_r: the bending part of omega_i - omega_j)
//   |M| <= eta R_mean |F_n|, eta = coefficient, |F_n| the normal force after damping (YADE's
//   |phys.normalForce|); the cap is applied only where eta R_mean |F_n| > 0 (as YADE: eta = 0, or a
//   contact whose damped force is clipped to 0, leaves the spring uncapped); a capped step dissipates
//   [(M_old + M_cap)/2 . (M_trial - M_old) - (|M_cap|^2 - |M_old|^2)/2] / k_r (as the Coulomb slip)
//   R_mean = (r_i + r_j)/2 for two spheres (YADE: (refR1 + refR2)/2); for a wall YADE's hertzian
//   facet has refR1 = 1e8 r (Ig2_Facet_Sphere_ScGeom(hertzian=True), measured), so
//   R_mean = (1e8 + 1) r / 2 and in practice a sphere-wall contact never reaches its cap.
//   The engine passes R_mean in.  M acts on i, -M on j (a pure couple, not split by lever arms).
//   Relation to model C for two equal spheres (R* = r/2, R_mean = r): eta = mu_r/2 gives the same cap
//   mu_r R* F_n; k_r = 2.25 k_n mu_r^2 R*^2 at a representative overlap gives the same stiffness.
//   Twisting (YADE's ktwist) is not modelled: the twist part of omega_i - omega_j is dropped.
#pragma once
#include "tangential.hpp"
#include "vec3.hpp"

namespace yadeext::contact {

enum class RollingModel : int { None = 0, ModelA = 1, ModelC = 2, Yade = 3 };

// YADE's Ig2_Facet_Sphere_ScGeom(hertzian=True) gives a facet the reference radius refR1 = 1e8 r
constexpr double kYadeFacetRadiusFactor = 1e8;

struct RollingParams {
    RollingModel model = RollingModel::None;
    double coefficient = 0.0;  // mu_r (A, C) or eta (yade), dimensionless
    double damping = 0.0;      // eta_r, fraction of critical (model C)
    double stiffness = 0.0;    // k_r, N m/rad (model yade)
};

struct RollingInput {
    Vec3 omega_i{}, omega_j{};  // angular velocities, rad/s (the relative rolling part is taken inside)
    Vec3 tangential_torque_i{}, tangential_torque_j{};  // this contact's friction torques (model A prediction)
    Vec3 normal{};             // unit normal, from j to i
    double normal_force;     // N, >= 0 (model yade: |F_n| after damping)
    double secant_stiffness; // F_n,el / delta, N/m (model C)
    double lever_i, lever_j; // m, centre-to-contact distances (lever_j = 0 for a wall)
    double effective_radius; // R*, m
    double inv_inertia_i, inv_inertia_j;  // 1/(kg m^2); 0 for fixed or rotation-blocked
    double rolling_inertia;  // I_r, kg m^2 (model C)
    double dt;
    double mean_radius;      // R_mean, m (model yade)
};

struct RollingResult {
    Vec3 torque_i{}, torque_j{};
    double stored_energy = 0.0;
    double dissipated = 0.0;  // J this step
};

YE_HD inline RollingResult rolling_resistance(const RollingParams& p, const RollingInput& in, Vec3& spring_history,
                                              bool& at_limit) {
    RollingResult r;
    if (p.model == RollingModel::None || (p.coefficient <= 0.0 && p.model != RollingModel::Yade)) return r;
    const Vec3 rel = in.omega_i - in.omega_j;
    const Vec3 w = rel - dot(rel, in.normal) * in.normal;
    if (p.model == RollingModel::Yade) {
        const double kr = p.stiffness;
        if (!(kr > 0.0)) { spring_history = Vec3{}; return r; }
        const Vec3 old = rotate_into_tangent_plane(spring_history, in.normal);
        Vec3 spring = old - (kr * in.dt) * w;
        const double limit = (p.coefficient * in.mean_radius) * in.normal_force;
        const double s2 = norm2(spring);
        at_limit = false;
        if (limit > 0.0 && s2 > limit * limit) {
            const Vec3 capped = (limit / std::sqrt(s2)) * spring;
            // as the Coulomb slip (friction.hpp): midpoint work minus the change of stored energy
            r.dissipated = (0.5 * dot(old + capped, spring - old) - 0.5 * (norm2(capped) - norm2(old))) / kr;
            spring = capped;
            at_limit = true;
        }
        spring_history = spring;
        r.torque_i = spring;
        r.torque_j = -spring;
        r.stored_energy = norm2(spring) / (2.0 * kr);
        return r;
    }
    if (p.model == RollingModel::ModelA) {
        const Vec3 pred = rel + (in.dt * in.inv_inertia_i) * in.tangential_torque_i -
                          (in.dt * in.inv_inertia_j) * in.tangential_torque_j;
        const Vec3 wp = pred - dot(pred, in.normal) * in.normal;
        const double wn = norm(wp);
        if (wn == 0.0 || in.normal_force <= 0.0) return r;
        const Vec3 dir = (1.0 / wn) * wp;
        double scale = 1.0;
        const double dw = p.coefficient * in.normal_force * (in.lever_i * in.inv_inertia_i + in.lever_j * in.inv_inertia_j) * in.dt;
        if (dw > wn) scale = wn / dw;
        const double m = scale * p.coefficient * in.normal_force;
        r.torque_i = (-m * in.lever_i) * dir;
        r.torque_j = (m * in.lever_j) * dir;
        // power the torques take from the bodies: -(M_i . omega_i + M_j . omega_j)
        r.dissipated = -(dot(r.torque_i, in.omega_i) + dot(r.torque_j, in.omega_j)) * in.dt;
        at_limit = true;
        return r;
    }
    // Model C
    const double kr = 2.25 * in.secant_stiffness * p.coefficient * p.coefficient * in.effective_radius * in.effective_radius;
    if (kr <= 0.0) { spring_history = Vec3{}; return r; }
    Vec3 spring = rotate_into_tangent_plane(spring_history, in.normal) - (kr * in.dt) * w;
    const double limit = p.coefficient * in.effective_radius * in.normal_force;
    const double s2 = norm2(spring);
    Vec3 damp{};
    if (s2 > limit * limit) {
        const double s = std::sqrt(s2);
        const Vec3 capped = (limit / s) * spring;
        r.dissipated = (s2 - limit * limit) / (2.0 * kr);
        spring = capped;
        at_limit = true;
    } else {
        at_limit = false;
        if (p.damping > 0.0) {
            const double cr = p.damping * 2.0 * std::sqrt(in.rolling_inertia * kr);
            damp = (-cr) * w;
            r.dissipated = cr * norm2(w) * in.dt;
        }
    }
    spring_history = spring;
    const Vec3 m = spring + damp;
    r.torque_i = m;
    r.torque_j = -m;
    r.stored_energy = norm2(spring) / (2.0 * kr);
    return r;
}

}  // namespace yadeext::contact
