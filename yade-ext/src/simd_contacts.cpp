// Vectorised contact law and sphere-sphere pass (yadeext/engine/simd_contacts.hpp), compiled once per
// Highway target (foreach_target.h re-includes this file for AVX3, AVX2, SSE4 and EMU128) and dispatched at
// run time.
//
// Bitwise rule: every lane repeats the scalar kernel's operations (contact_law.hpp and the sub-model headers,
// the engine's ContactState construction in engine.cpp) in the same order. The comments "// scalar: ..."
// quote the expression mirrored where the order is not obvious. Branches become masks; a lane takes the
// value the scalar branch would have produced, never "x + 0" where the scalar code does not add (that would
// turn -0 into +0). The build has -ffp-contract=off: the AVX2/AVX3 targets enable FMA instructions, and GCC
// would otherwise fuse a*b + c.

#undef HWY_TARGET_INCLUDE
#undef YE_SIMD_256
#define HWY_TARGET_INCLUDE "simd_contacts.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <cstring>

#include "yadeext/contact/contact_law.hpp"
#include "yadeext/engine/simd_contacts.hpp"

#ifndef YADEEXT_SIMD_ONCE
#define YADEEXT_SIMD_ONCE
namespace yadeext::engine::simd {
// Scalar pieces called from the lanes, compiled once with the baseline flags (not per target).
double jkr_cold_solve(double e);
void scalar_contact(const LawUniform& u, const contact::ContactState& cs, contact::ContactHistory& h,
                    contact::ContactOutput& o, bool distance_fast);
}  // namespace yadeext::engine::simd
#endif

HWY_BEFORE_NAMESPACE();
namespace yadeext::engine::simd {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DD = hn::ScalableTag<double>;
using DU = hn::RebindToUnsigned<DD>;
using DI = hn::RebindToSigned<DD>;
using VI = hn::Vec<DI>;
using DF = hn::Rebind<float, DD>;
using VR = hn::Vec<DD>;   // one hardware vector of doubles
using MR = hn::Mask<DD>;
using VUR = hn::Vec<DU>;
using MUR = hn::Mask<DU>;

// ---------------------------------------------------------------------------------------------- bundles
// The law runs on bundles of kN independent hardware vectors: every operation is issued for each of them in
// turn, so the law's long dependency chain (sqrt -> div -> sqrt ..., ~300 cycles a contact) of one vector
// overlaps with the others' in the CPU's reorder window (one vector's law alone, ~450 instructions, fills it
// and stalls). The bundle is lane-wise exactly the hardware vector: the same operations per lane.
// (AVX-512 has 32 vector registers: two vectors a bundle cost few spills; AVX2 and SSE4 have 16, where a second
// vector's spills cost about what the overlap gains, so they run one)
#if HWY_TARGET == HWY_SCALAR
constexpr int kN = 4;
#elif HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
constexpr int kN = 2;
#else
constexpr int kN = 1;
#endif
struct V { VR p[kN]; };
struct M { MR p[kN]; };
struct VU { VUR p[kN]; };
struct MU { MUR p[kN]; };
#define YE_EACH(stmt) for (int q = 0; q < kN; ++q) { stmt; }
HWY_INLINE V operator+(const V& a, const V& b) { V r; YE_EACH(r.p[q] = a.p[q] + b.p[q]) return r; }
HWY_INLINE V operator-(const V& a, const V& b) { V r; YE_EACH(r.p[q] = a.p[q] - b.p[q]) return r; }
HWY_INLINE V operator*(const V& a, const V& b) { V r; YE_EACH(r.p[q] = a.p[q] * b.p[q]) return r; }
HWY_INLINE V operator/(const V& a, const V& b) { V r; YE_EACH(r.p[q] = a.p[q] / b.p[q]) return r; }
HWY_INLINE M operator<(const V& a, const V& b) { M r; YE_EACH(r.p[q] = a.p[q] < b.p[q]) return r; }
HWY_INLINE M operator<=(const V& a, const V& b) { M r; YE_EACH(r.p[q] = a.p[q] <= b.p[q]) return r; }
HWY_INLINE M operator>(const V& a, const V& b) { M r; YE_EACH(r.p[q] = a.p[q] > b.p[q]) return r; }
HWY_INLINE M operator>=(const V& a, const V& b) { M r; YE_EACH(r.p[q] = a.p[q] >= b.p[q]) return r; }
HWY_INLINE M operator==(const V& a, const V& b) { M r; YE_EACH(r.p[q] = a.p[q] == b.p[q]) return r; }
namespace lw {  // the hn:: operations the law uses, on bundles
HWY_INLINE V Sqrt(const V& a) { V r; YE_EACH(r.p[q] = hn::Sqrt(a.p[q])) return r; }
HWY_INLINE V Neg(const V& a) { V r; YE_EACH(r.p[q] = hn::Neg(a.p[q])) return r; }
HWY_INLINE V Abs(const V& a) { V r; YE_EACH(r.p[q] = hn::Abs(a.p[q])) return r; }
HWY_INLINE V IfThenElse(const M& m, const V& a, const V& b) { V r; YE_EACH(r.p[q] = hn::IfThenElse(m.p[q], a.p[q], b.p[q])) return r; }
HWY_INLINE V IfThenElseZero(const M& m, const V& a) { V r; YE_EACH(r.p[q] = hn::IfThenElseZero(m.p[q], a.p[q])) return r; }
HWY_INLINE V IfThenZeroElse(const M& m, const V& a) { V r; YE_EACH(r.p[q] = hn::IfThenZeroElse(m.p[q], a.p[q])) return r; }
HWY_INLINE VU IfThenElse(const MU& m, const VU& a, const VU& b) { VU r; YE_EACH(r.p[q] = hn::IfThenElse(m.p[q], a.p[q], b.p[q])) return r; }
HWY_INLINE VU IfThenElseZero(const MU& m, const VU& a) { VU r; YE_EACH(r.p[q] = hn::IfThenElseZero(m.p[q], a.p[q])) return r; }
HWY_INLINE M And(const M& a, const M& b) { M r; YE_EACH(r.p[q] = hn::And(a.p[q], b.p[q])) return r; }
HWY_INLINE M Or(const M& a, const M& b) { M r; YE_EACH(r.p[q] = hn::Or(a.p[q], b.p[q])) return r; }
HWY_INLINE M AndNot(const M& a, const M& b) { M r; YE_EACH(r.p[q] = hn::AndNot(a.p[q], b.p[q])) return r; }
HWY_INLINE M Not(const M& a) { M r; YE_EACH(r.p[q] = hn::Not(a.p[q])) return r; }
HWY_INLINE VU And(const VU& a, const VU& b) { VU r; YE_EACH(r.p[q] = hn::And(a.p[q], b.p[q])) return r; }
HWY_INLINE VU Or(const VU& a, const VU& b) { VU r; YE_EACH(r.p[q] = hn::Or(a.p[q], b.p[q])) return r; }
HWY_INLINE VU AndNot(const VU& a, const VU& b) { VU r; YE_EACH(r.p[q] = hn::AndNot(a.p[q], b.p[q])) return r; }
HWY_INLINE MU TestBit(const VU& a, const VU& b) { MU r; YE_EACH(r.p[q] = hn::TestBit(a.p[q], b.p[q])) return r; }
HWY_INLINE M RebindMask(DD, const MU& m) { M r; YE_EACH(r.p[q] = hn::RebindMask(DD(), m.p[q])) return r; }
HWY_INLINE MU RebindMask(DU, const M& m) { MU r; YE_EACH(r.p[q] = hn::RebindMask(DU(), m.p[q])) return r; }
HWY_INLINE bool AllFalse(DD, const M& m) {
    bool all = true;
    YE_EACH(all = all && hn::AllFalse(DD(), m.p[q]))
    return all;
}
HWY_INLINE bool AllTrue(DD, const M& m) {
    bool all = true;
    YE_EACH(all = all && hn::AllTrue(DD(), m.p[q]))
    return all;
}
HWY_INLINE V Set(DD, double x) { V r; YE_EACH(r.p[q] = hn::Set(DD(), x)) return r; }
HWY_INLINE VU Set(DU, uint64_t x) { VU r; YE_EACH(r.p[q] = hn::Set(DU(), x)) return r; }
HWY_INLINE V Zero(DD) { V r; YE_EACH(r.p[q] = hn::Zero(DD())) return r; }
HWY_INLINE VU Zero(DU) { VU r; YE_EACH(r.p[q] = hn::Zero(DU())) return r; }
HWY_INLINE V BitCast(DD, const VU& a) { V r; YE_EACH(r.p[q] = hn::BitCast(DD(), a.p[q])) return r; }
HWY_INLINE VU BitCast(DU, const V& a) { VU r; YE_EACH(r.p[q] = hn::BitCast(DU(), a.p[q])) return r; }
}  // namespace lw
constexpr size_t kL = hn::MaxLanes(DD());  // lanes of one hardware vector
constexpr size_t kB = kL * kN;             // contacts of one bundle

constexpr unsigned kSliding = contact::kSliding, kRolling = contact::kRollingAtLimit,
                   kAttached = contact::kAdhesionAttached;

// ---------------------------------------------------------------------------------------------- V3 algebra
// The operators of vec3.hpp, lane-wise, in the same order.
struct V3 {
    V x, y, z;
};
HWY_INLINE V3 operator+(const V3& a, const V3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
HWY_INLINE V3 operator-(const V3& a, const V3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
HWY_INLINE V3 neg(const V3& a) { return {lw::Neg(a.x), lw::Neg(a.y), lw::Neg(a.z)}; }
HWY_INLINE V3 operator*(const V& s, const V3& a) { return {s * a.x, s * a.y, s * a.z}; }
HWY_INLINE V dot(const V3& a, const V3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
HWY_INLINE V3 cross(const V3& a, const V3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
HWY_INLINE V norm2(const V3& a) { return dot(a, a); }
HWY_INLINE V3 sel(const M& m, const V3& a, const V3& b) {
    return {lw::IfThenElse(m, a.x, b.x), lw::IfThenElse(m, a.y, b.y), lw::IfThenElse(m, a.z, b.z)};
}
HWY_INLINE V3 zero3() {
    const DD d;
    return {lw::Zero(d), lw::Zero(d), lw::Zero(d)};
}
HWY_INLINE V set(double x) { return lw::Set(DD(), x); }
HWY_INLINE V zero() { return lw::Zero(DD()); }
HWY_INLINE M flag(const VU& flags, unsigned bit) {
    return lw::RebindMask(DD(), lw::TestBit(flags, lw::Set(DU(), uint64_t{bit})));
}
HWY_INLINE VU set_flag(const M& m, const VU& flags, unsigned bit) {
    const DU du;
    const VU b = lw::Set(du, uint64_t{bit});
    return lw::IfThenElse(lw::RebindMask(du, m), lw::Or(flags, b), lw::AndNot(b, flags));
}

// ---------------------------------------------------------------------------------------------- lane state
struct In {  // ContactState
    V3 n;
    V ov;
    V3 rv, wi, wj;
    V li, lj, R, m, iii, iij, Ir, Rm, mref;
    // JKR constants (LawKind::Jkr)
    V jc_radius, jc_overlap, jc_force, jc_dc, jc_break, jc_loop, jc_pulloff;
};
struct Hist {  // ContactHistory
    V3 tf, rt;
    VU flags;
    V root;
    V kp;  // tangential_stiffness_prev (mindlin_rescale)
};
struct Out {  // ContactOutput
    V3 f, ti, tj;
    V fn, el, dd, fd, rd, ad;
};

// The pair's constants, broadcast once per batch.
struct Uni {
    const contact::PairParams* p;
    V dt, twoE, dfac, tratio, tdratio, mus, mud, rcoef, rdamp2, rstiff, krdt;
    V da, frac, g, e43, w;
    bool want_energy, clip, yade_style, tdamp, roll_on, rdamp_on, rescale;
    contact::RollingModel roll;
    contact::AdhesionModel adh;
    contact::JkrBreak jkr_break;
    double energy_poly_c;  // jkr_energy_poly(cbrt(4) - 1), as jkr_normal_cached computes it
};

HWY_INLINE Uni make_uni(const LawUniform& u) {
    const contact::PairParams& p = *u.pp;
    Uni q;
    q.p = &p;
    q.dt = set(u.dt);
    q.twoE = set(2.0 * p.hertz.effective_modulus);  // scalar: 2.0 * p.effective_modulus * root
    q.dfac = set(p.normal_damping.factor);
    q.tratio = set(p.tangential_stiffness_ratio);
    q.tdratio = set(p.tangential_damping_ratio);
    q.mus = set(p.friction.static_coefficient);
    q.mud = set(p.friction.dynamic_coefficient);
    q.rcoef = set(p.rolling.coefficient);
    q.rdamp2 = set(p.rolling.damping * 2.0);  // scalar: p.damping * 2.0 * std::sqrt(...)
    q.rstiff = set(p.rolling.stiffness);
    q.krdt = set(p.rolling.stiffness * u.dt);  // model yade: (kr * in.dt)
    q.da = set(p.adhesion.adhesive_distance);
    q.frac = set(p.adhesion.model == contact::AdhesionModel::Constant ? p.adhesion.force_fraction
                                                                       : p.adhesion.stiffness_fraction);
    q.g = set(u.gravity_magnitude);
    q.e43 = set((4.0 / 3.0) * p.hertz.effective_modulus);  // scalar: (4.0 / 3.0) * E * std::sqrt(R * d_a)
    q.w = set(p.adhesion.work_of_adhesion);
    q.want_energy = u.want_energy;
    q.clip = p.normal_damping.clip_attraction;
    q.yade_style = p.normal_damping.yade_style;
    q.tdamp = p.tangential_damping.factor > 0.0;
    q.rescale = p.mindlin.model == contact::TangentialModel::MindlinRescale;
    q.roll = p.rolling.model;
    q.roll_on = !(p.rolling.model == contact::RollingModel::None ||
                  (p.rolling.coefficient <= 0.0 && p.rolling.model != contact::RollingModel::Yade));
    q.rdamp_on = p.rolling.damping > 0.0;
    q.adh = p.adhesion.model;
    q.jkr_break = p.adhesion.break_control;
    q.energy_poly_c = contact::jkr_energy_poly(std::cbrt(4.0) - 1.0);
    return q;
}

// ---------------------------------------------------------------------------------------------- sub-models
struct HertzV {
    V force, stiffness, energy;
};
// hertz.hpp hertz_normal
HWY_INLINE HertzV hertz(const Uni& u, const V& R, const V& ov) {
    const M pos = lw::Not(ov <= zero());  // scalar: if (overlap <= 0.0) return r;
    const V root = lw::Sqrt(R * ov);
    const V stiff = u.twoE * root;
    const V force = set(2.0 / 3.0) * stiff * ov;
    HertzV r;
    r.stiffness = lw::IfThenElseZero(pos, stiff);
    r.force = lw::IfThenElseZero(pos, force);
    r.energy = lw::IfThenElseZero(pos, set(0.4) * force * ov);
    return r;
}

// damping.hpp damping_coefficient
HWY_INLINE V damping_coefficient(const Uni& u, const V& stiffness, const V& m) { return u.dfac * lw::Sqrt(stiffness * m); }

// tangential.hpp rotate_into_tangent_plane
HWY_INLINE V3 rotate_into_tangent_plane(const V3& h, const V3& n) {
    const V len2 = norm2(h);
    const V3 t = h - dot(h, n) * n;
    const V t2 = norm2(t);
    const V3 r = lw::Sqrt(len2 / t2) * t;
    return sel(len2 == zero(), h, sel(t2 == zero(), zero3(), r));
}

// contact_law.hpp tangential_and_rolling (with friction.hpp coulomb_limit and rolling.hpp rolling_resistance)
HWY_INLINE void tangential_and_rolling(const Uni& u, const In& s, Hist& h, const V& vn, const V& nstiff, const V& cn,
                                       const V& load, const V& fn, const V& secant, Out& o) {
    const V3& n = s.n;
    const V3 vt = s.rv - vn * n;
    const V kt = u.tratio * nstiff;
    V3 old = rotate_into_tangent_plane(h.tf, n);
    if (u.rescale) {  // tangential.hpp mindlin_rescale
        old = sel(kt < h.kp, (kt / h.kp) * old, old);
        h.kp = kt;
    }
    const V3 trial = old - (kt * u.dt) * vt;
    // coulomb_limit
    const V fnl = lw::IfThenElseZero(load > zero(), load);
    const M was = flag(h.flags, kSliding);
    const V limit = lw::IfThenElse(was, u.mud, u.mus) * fnl;
    const V t2 = norm2(trial);
    const M stick = t2 <= limit * limit;
    // the sliding side only when some lane slides (every lane takes the side the scalar branch would)
    V3 elastic = trial;
    V fr_dis = zero();
    if (!lw::AllTrue(DD(), stick)) {
        const V t = lw::Sqrt(t2);
        const V slide = u.mud * fnl;
        const V3 el_slide = (slide / t) * trial;
        const V3 mid = set(0.5) * (old + el_slide);
        const V dis = (dot(mid, trial - old) - set(0.5) * (slide * slide - norm2(old))) / kt;
        elastic = sel(stick, trial, el_slide);
        fr_dis = lw::IfThenElseZero(lw::AndNot(stick, kt > zero()), dis);
    }
    h.tf = elastic;
    h.flags = set_flag(lw::Not(stick), h.flags, kSliding);
    V3 ft = elastic;
    if (u.tdamp) {
        const V ct = cn * u.tdratio;
        V3 ftd = elastic - ct * vt;
        if (!u.yade_style) {
            const V cap = u.mus * fnl;  // scalar: static_coefficient * (coulomb_load > 0.0 ? coulomb_load : 0.0)
            const V f2 = norm2(ftd);
            const M over = f2 > cap * cap;
            if (!lw::AllFalse(DD(), over)) ftd = sel(over, (cap / lw::Sqrt(f2)) * ftd, ftd);
        }
        const V dd2 = o.dd - dot(ftd - elastic, vt) * u.dt;
        ft = sel(stick, ftd, ft);
        o.dd = lw::IfThenElse(stick, dd2, o.dd);
    }
    o.fd = fr_dis;
    o.f = fn * n + ft;
    const V3 nxft = cross(n, ft);
    o.ti = lw::Neg(s.li) * nxft;
    o.tj = lw::Neg(s.lj) * nxft;
    if (u.roll != contact::RollingModel::None) {
        // rolling_resistance; r = {} unless a branch below sets it
        V3 rti = zero3(), rtj = zero3();
        V rdis = zero(), rst = zero();
        if (u.roll_on) {
            const V nf = u.roll == contact::RollingModel::Yade ? lw::Abs(fn) : fnl;
            const V3 rel = s.wi - s.wj;
            const V3 w = rel - dot(rel, n) * n;
            if (u.roll == contact::RollingModel::Yade) {
                if (!(u.p->rolling.stiffness > 0.0)) {
                    h.rt = zero3();
                } else {
                    const V3 rold = rotate_into_tangent_plane(h.rt, n);
                    const V3 spring = rold - u.krdt * w;
                    const V rlimit = (u.rcoef * s.Rm) * nf;
                    const V s2 = norm2(spring);
                    const M cap = lw::And(rlimit > zero(), s2 > rlimit * rlimit);
                    const V3 capped = (rlimit / lw::Sqrt(s2)) * spring;
                    const V cdis = (set(0.5) * dot(rold + capped, spring - rold) - set(0.5) * (norm2(capped) - norm2(rold))) /
                                   u.rstiff;
                    const V3 sp = sel(cap, capped, spring);
                    rdis = lw::IfThenElseZero(cap, cdis);
                    h.flags = set_flag(cap, h.flags, kRolling);
                    h.rt = sp;
                    rti = sp;
                    rtj = neg(sp);
                    rst = norm2(sp) / (set(2.0) * u.rstiff);
                }
            } else if (u.roll == contact::RollingModel::ModelA) {
                const V3 pred = rel + (u.dt * s.iii) * o.ti - (u.dt * s.iij) * o.tj;
                const V3 wp = pred - dot(pred, n) * n;
                const V wn = lw::Sqrt(norm2(wp));
                const M act = lw::Not(lw::Or(wn == zero(), nf <= zero()));  // scalar: if (wn == 0.0 || nf <= 0.0) return r;
                const V3 dir = (set(1.0) / wn) * wp;
                const V dw = u.rcoef * nf * (s.li * s.iii + s.lj * s.iij) * u.dt;
                const V scale = lw::IfThenElse(dw > wn, wn / dw, set(1.0));
                const V mm = scale * u.rcoef * nf;
                const V3 ti = (lw::Neg(mm) * s.li) * dir;
                const V3 tj = (mm * s.lj) * dir;
                const V dis_a = lw::Neg(dot(ti, s.wi) + dot(tj, s.wj)) * u.dt;
                rti = sel(act, ti, zero3());
                rtj = sel(act, tj, zero3());
                rdis = lw::IfThenElseZero(act, dis_a);
                h.flags = lw::IfThenElse(lw::RebindMask(DU(), act), lw::Or(h.flags, lw::Set(DU(), uint64_t{kRolling})), h.flags);
            } else {  // model C
                const V kr = set(2.25) * secant * u.rcoef * u.rcoef * s.R * s.R;
                const M act = lw::Not(kr <= zero());  // scalar: if (kr <= 0.0) { spring_history = {}; return r; }
                const V3 spring = rotate_into_tangent_plane(h.rt, n) - (kr * u.dt) * w;
                const V climit = u.rcoef * s.R * nf;
                const V s2 = norm2(spring);
                const M cap = s2 > climit * climit;
                const V3 capped = (climit / lw::Sqrt(s2)) * spring;
                const V cdis = (s2 - climit * climit) / (set(2.0) * kr);
                V3 damp = zero3();
                V ddis = zero();
                if (u.rdamp_on) {
                    const V cr = u.rdamp2 * lw::Sqrt(s.Ir * kr);
                    damp = sel(cap, zero3(), lw::Neg(cr) * w);
                    ddis = cr * norm2(w) * u.dt;
                }
                const V3 sp = sel(cap, capped, spring);
                const V dis_c = lw::IfThenElse(cap, cdis, u.rdamp_on ? ddis : zero());
                const V3 mtot = sp + damp;
                const M act_cap = lw::And(act, cap);
                const M act_free = lw::AndNot(cap, act);
                const DU du;
                const VU rb = lw::Set(du, uint64_t{kRolling});
                h.flags = lw::IfThenElse(lw::RebindMask(du, act_cap), lw::Or(h.flags, rb),
                                         lw::IfThenElse(lw::RebindMask(du, act_free), lw::AndNot(rb, h.flags), h.flags));
                h.rt = sel(act, sp, zero3());
                rti = sel(act, mtot, zero3());
                rtj = sel(act, neg(mtot), zero3());
                rdis = lw::IfThenElseZero(act, dis_c);
                rst = lw::IfThenElseZero(act, norm2(sp) / (set(2.0) * kr));
            }
        }
        o.ti = o.ti + rti;
        o.tj = o.tj + rtj;
        o.rd = rdis;
        o.el = o.el + rst;
    }
    if (u.want_energy) o.el = lw::IfThenElse(kt > zero(), o.el + norm2(h.tf) / (set(2.0) * kt), o.el);
}

// ---------------------------------------------------------------------------------------------- the laws
HWY_INLINE Out zero_out() {
    Out o;
    o.f = o.ti = o.tj = zero3();
    o.fn = o.el = o.dd = o.fd = o.rd = o.ad = zero();
    return o;
}

// evaluate_hertz_contact
HWY_INLINE Out law_hertz(const Uni& u, const In& s, Hist& h) {
    Out o = zero_out();
    const HertzV el = hertz(u, s.R, s.ov);
    const V vn = dot(s.rv, s.n);
    const V orate = lw::Neg(vn);
    const V cn = damping_coefficient(u, el.stiffness, s.m);
    V fn = el.force + cn * orate;
    if (u.clip) fn = lw::IfThenZeroElse(fn < zero(), fn);
    const V fdamp = fn - el.force;
    o.dd = fdamp * orate * u.dt;
    o.fn = fn;
    // (the secant stiffness is only read by rolling model C)
    const V secant = u.roll == contact::RollingModel::ModelC ? lw::IfThenElseZero(s.ov > zero(), el.force / s.ov) : zero();
    tangential_and_rolling(u, s, h, vn, el.stiffness, cn, fn, fn, secant, o);
    if (u.want_energy) o.el = o.el + el.energy;
    return o;
}

// evaluate_distance_contact (adhesive-distance model, touching pair)
HWY_INLINE Out law_distance(const Uni& u, const In& s, Hist& h) {
    Out o = zero_out();
    const HertzV el = hertz(u, s.R, s.ov);
    const M in_range = lw::Neg(s.ov) < u.da;  // scalar: if (!(-overlap < p.adhesive_distance)) return 0.0;
    V fa, ua;
    if (u.adh == contact::AdhesionModel::Constant) {
        fa = lw::IfThenElseZero(in_range, u.frac * s.mref * u.g);
        ua = lw::Neg(fa) * (u.da + s.ov);
    } else {
        const V kref = u.e43 * lw::Sqrt(s.R * u.da);
        const V kc = u.frac * kref;
        fa = lw::IfThenElseZero(in_range, lw::IfThenElse(s.ov >= zero(), kc * u.da, kc * (u.da + s.ov)));
        const V sg = u.da + s.ov;
        const V ein = set(-0.5) * kc * u.da * u.da - kc * u.da * s.ov;
        const V egap = set(-0.5) * kc * sg * sg;
        ua = lw::IfThenElseZero(in_range, lw::IfThenElse(s.ov >= zero(), ein, egap));
    }
    const V force = el.force - fa;
    h.flags = lw::AndNot(lw::Set(DU(), uint64_t{kAttached}), h.flags);
    const V vn = dot(s.rv, s.n);
    const V orate = lw::Neg(vn);
    const V cn = damping_coefficient(u, el.stiffness, s.m);
    V fn = force + cn * orate;
    const V floor = lw::IfThenElseZero(force < zero(), force);
    fn = lw::IfThenElse(fn < floor, floor, fn);
    o.dd = (fn - force) * orate * u.dt;
    o.fn = fn;
    const V load = lw::IfThenElseZero(el.force > zero(), el.force);  // distance_coulomb_load
    tangential_and_rolling(u, s, h, vn, el.stiffness, cn, load, fn, set(2.0 / 3.0) * el.stiffness, o);
    if (u.want_energy) o.el = o.el + (el.energy + ua);
    return o;
}

// evaluate_contact for an adhesive-distance pair at any overlap: evaluate_distance_contact while touching
// (plain_hertz_normal's test: !(overlap <= 0)), else evaluate_adhesive_contact across the gap: the attraction
// alone within the adhesive distance (springs reset), nothing beyond it (history reset).
HWY_INLINE Out law_distance_any(const Uni& u, const In& s, Hist& h) {
    const M touching = lw::Not(s.ov <= zero());
    const Hist h0 = h;
    Out o = law_distance(u, s, h);
    if (lw::AllTrue(DD(), touching)) return o;
    const M in_range = lw::Neg(s.ov) < u.da;
    V fa, ua;
    if (u.adh == contact::AdhesionModel::Constant) {
        fa = lw::IfThenElseZero(in_range, u.frac * s.mref * u.g);
        ua = lw::Neg(fa) * (u.da + s.ov);
    } else {
        const V kref = u.e43 * lw::Sqrt(s.R * u.da);
        const V kc = u.frac * kref;
        fa = lw::IfThenElseZero(in_range, lw::IfThenElse(s.ov >= zero(), kc * u.da, kc * (u.da + s.ov)));
        const V sg = u.da + s.ov;
        ua = lw::IfThenElseZero(in_range, lw::IfThenElse(s.ov >= zero(), set(-0.5) * kc * u.da * u.da - kc * u.da * s.ov,
                                                         set(-0.5) * kc * sg * sg));
    }
    const V fn = zero() - fa;  // r.force = r.repulsive_force (0) - fa
    const M gap_in = lw::AndNot(touching, in_range);  // interacting across the gap
    const M gap_out = lw::AndNot(touching, lw::Not(in_range));  // inert
    const DU du;
    const VU keep = lw::Set(du, ~uint64_t{kSliding | kRolling | kAttached});
    o.f = sel(touching, o.f, sel(gap_in, fn * s.n, zero3()));
    o.ti = sel(touching, o.ti, zero3());
    o.tj = sel(touching, o.tj, zero3());
    o.fn = lw::IfThenElse(touching, o.fn, lw::IfThenElseZero(gap_in, fn));
    o.dd = lw::IfThenElseZero(touching, o.dd);
    o.fd = lw::IfThenElseZero(touching, o.fd);
    o.rd = lw::IfThenElseZero(touching, o.rd);
    const V eg = u.want_energy ? zero() + (zero() + ua) : zero();  // 0 + an.energy, an.energy = 0 + ua
    o.el = lw::IfThenElse(touching, o.el, lw::IfThenElseZero(gap_in, eg));
    const MU tu = lw::RebindMask(du, touching), gi = lw::RebindMask(du, gap_in);
    h.tf = sel(touching, h.tf, zero3());
    h.rt = sel(touching, h.rt, zero3());
    h.kp = lw::IfThenElseZero(touching, h.kp);
    h.flags = lw::IfThenElse(tu, h.flags, lw::IfThenElseZero(gi, lw::And(h0.flags, keep)));
    h.root = lw::IfThenElse(touching, h.root, lw::IfThenElseZero(gap_in, h0.root));
    (void)gap_out;
    return o;
}

// evaluate_adhesive_contact with dmt_normal
HWY_INLINE Out law_dmt(const Uni& u, const In& s, Hist& h) {
    Out o = zero_out();
    const M inter = s.ov >= zero();  // dmt_normal: if (!(overlap >= 0.0)) return r;
    h.flags = lw::AndNot(lw::Set(DU(), uint64_t{kAttached}), h.flags);
    const HertzV el = hertz(u, s.R, s.ov);
    const V fad = set(2.0 * M_PI) * u.w * s.R;  // scalar: 2.0 * M_PI * w * R
    const V aforce = el.force - fad;
    const V energy = el.energy - fad * s.ov;
    const V vn = dot(s.rv, s.n);
    const V orate = lw::Neg(vn);
    const V cn = damping_coefficient(u, el.stiffness, s.m);
    const V viscous = cn * orate;
    V fn;
    if (u.yade_style) {  // dmt_damped_normal_yade
        const M capv = lw::And(aforce + viscous < zero(), lw::Abs(viscous) > fad);
        const V vcap = lw::IfThenElse(viscous > zero(), fad, lw::Neg(fad));
        fn = aforce + lw::IfThenElse(capv, vcap, viscous);
    } else {
        fn = aforce + viscous;
        const V floor = lw::IfThenElseZero(aforce < zero(), aforce);
        fn = lw::IfThenElse(fn < floor, floor, fn);
    }
    o.dd = (fn - aforce) * orate * u.dt;
    o.fn = fn;
    const V load = fad + lw::Abs(fn);  // dmt_coulomb_load_yade
    tangential_and_rolling(u, s, h, vn, el.stiffness, cn, load, fn, set(2.0 / 3.0) * el.stiffness, o);
    if (u.want_energy) o.el = o.el + energy;
    // not interacting: the history reset, no output
    const Out z = zero_out();
    o.f = sel(inter, o.f, z.f);
    o.ti = sel(inter, o.ti, z.ti);
    o.tj = sel(inter, o.tj, z.tj);
    o.fn = lw::IfThenElseZero(inter, o.fn);
    o.el = lw::IfThenElseZero(inter, o.el);
    o.dd = lw::IfThenElseZero(inter, o.dd);
    o.fd = lw::IfThenElseZero(inter, o.fd);
    o.rd = lw::IfThenElseZero(inter, o.rd);
    h.tf = sel(inter, h.tf, zero3());
    h.rt = sel(inter, h.rt, zero3());
    h.kp = lw::IfThenElseZero(inter, h.kp);
    h.flags = lw::IfThenElseZero(lw::RebindMask(DU(), inter), h.flags);
    h.root = lw::IfThenElseZero(inter, h.root);
    return o;
}

// jkr_energy_poly
HWY_INLINE V jkr_energy_poly(const V& v) {
    const V lo = v * v *
                 (set(-5.0) +
                  v * (set(-34.0 / 3.0) +
                       v * (set(-25.0 / 3.0) +
                            v * (set(14.0 / 5.0) +
                                 v * (set(28.0 / 3.0) +
                                      v * (set(22.0 / 3.0) + v * (set(3.0) + v * (set(2.0 / 3.0) + v / set(15.0)))))))));
    const V uu = set(1.0) + v, u3 = uu * uu * uu, u4 = u3 * uu;
    const V hi = u4 * (set(1.0) + u3 * (set(-2.0 / 3.0) + u3 / set(15.0))) - set(0.4);
    return lw::IfThenElse(v <= set(0.5), lo, hi);
}

// jkr_solve_excess_warm on the lanes of `todo`; lanes that need the cold solve (jkr_solve_excess) get it
// from the scalar code, one at a time.
HWY_INLINE V jkr_solve_warm(const V& e, const V& v0, const M& todo) {
    const DD d;
    // scalar: if (!(e > 0.0) || !(e < 1e300) || !(v0 > 0.0) || !(v0 < 1e75)) return jkr_solve_excess(e);
    const M warm_ok = lw::And(lw::And(e > zero(), e < set(1e300)), lw::And(v0 > zero(), v0 < set(1e75)));
    M active = lw::And(todo, warm_ok);
    M cold = lw::AndNot(warm_ok, todo);
    V v = v0;
    for (int it = 1; it <= 3 && !lw::AllFalse(d, active); ++it) {
        const V g = v * v * (set(6.0) + v * (set(4.0) + v)) - e;
        const M done_g = lw::And(active, g == zero());
        const V d1 = v * (set(12.0) + v * (set(12.0) + set(4.0) * v));
        const V d2 = set(12.0) + v * (set(24.0) + set(12.0) * v);
        const V inv = set(1.0) / d1;
        const V q = g * inv;
        const V step = q / (set(1.0) - set(0.5) * q * d2 * inv);
        const V vn = v - step;
        const M live = lw::AndNot(done_g, active);
        const M inrange = lw::And(vn > zero(), vn < set(1e75));
        cold = lw::Or(cold, lw::AndNot(inrange, live));  // the warm loop breaks: cold solve
        const M ok = lw::And(live, inrange);
        v = lw::IfThenElse(ok, vn, v);
        const M conv = lw::And(ok, lw::Abs(q) <= set(1e-6) * v);
        active = lw::AndNot(conv, ok);
    }
    cold = lw::Or(cold, active);  // not converged in 3 steps
    if (!lw::AllFalse(d, cold)) {
        HWY_ALIGN double ev[kB], vv[kB], cm[kB];
        const V cmv = lw::IfThenElseZero(cold, set(1.0));
        for (int q = 0; q < kN; ++q) {
            hn::Store(e.p[q], d, ev + q * kL);
            hn::Store(v.p[q], d, vv + q * kL);
            hn::Store(cmv.p[q], d, cm + q * kL);
        }
        for (size_t l = 0; l < kB; ++l)
            if (cm[l] != 0.0) vv[l] = jkr_cold_solve(ev[l]);
        for (int q = 0; q < kN; ++q) v.p[q] = hn::Load(d, vv + q * kL);
    }
    return v;
}

// evaluate_adhesive_contact with jkr_normal_cached (w > 0)
HWY_INLINE Out law_jkr(const Uni& u, const In& s, Hist& h) {
    const DD d;
    Out o = zero_out();
    const M was_att = flag(h.flags, kAttached);
    // not attached and not touching: nothing (root = 0); the history is reset below (not interacting)
    const M inert = lw::AndNot(was_att, lw::Not(s.ov >= zero()));
    const V y = s.jc_overlap;
    const V e0 = (s.ov + set(3.0) * y) / y;
    const V e = lw::IfThenElse(lw::Not(e0 < set(1.0)), e0, (s.ov - s.jc_dc) / y);
    const M broken_c = u.jkr_break == contact::JkrBreak::Displacement ? (e < zero()) : (s.ov < s.jc_break);
    const M broken = lw::AndNot(inert, lw::And(was_att, broken_c));
    const M inter = lw::Not(lw::Or(inert, broken));
    const V v = jkr_solve_warm(lw::IfThenZeroElse(e < zero(), e), h.root, inter);
    V root;  // stored as float
    YE_EACH(root.p[q] = hn::PromoteTo(d, hn::DemoteTo(DF(), v.p[q])))
    const V uu = set(1.0) + v;
    const V a = s.jc_radius * uu * uu;
    const V u3 = uu * uu * uu;
    const V aforce = s.jc_force * u3 * (u3 / set(6.0) - set(1.0));
    const V dstiff = u.twoE * a;  // jkr_damping_stiffness: 2.0 * E * contact_radius
    // the branch (attached): damping only while touching (always, on the branch)
    const V vn = dot(s.rv, s.n);
    const V orate = lw::Neg(vn);
    const V cn = damping_coefficient(u, dstiff, s.m);
    const V viscous = cn * orate;
    V fn = aforce + viscous;
    const V floor = lw::IfThenElseZero(aforce < zero(), aforce);
    fn = lw::IfThenElse(fn < floor, floor, fn);
    o.dd = (fn - aforce) * orate * u.dt;
    o.fn = fn;
    const V load = lw::Abs(aforce + set(2.0) * s.jc_pulloff);  // jkr_coulomb_load
    h.flags = set_flag(inter, h.flags, kAttached);
    tangential_and_rolling(u, s, h, vn, dstiff, cn, load, fn, set(2.0 / 3.0) * dstiff, o);
    if (u.want_energy) {
        const V energy = s.jc_force * y * (jkr_energy_poly(v) - set(u.energy_poly_c));
        o.el = o.el + energy;
    }
    // broken or inert: history reset, no force; a broken neck releases the loop energy
    const Out z = zero_out();
    o.f = sel(inter, o.f, z.f);
    o.ti = sel(inter, o.ti, z.ti);
    o.tj = sel(inter, o.tj, z.tj);
    o.fn = lw::IfThenElseZero(inter, o.fn);
    o.el = lw::IfThenElseZero(inter, o.el);
    o.dd = lw::IfThenElseZero(inter, o.dd);
    o.fd = lw::IfThenElseZero(inter, o.fd);
    o.rd = lw::IfThenElseZero(inter, o.rd);
    o.ad = lw::IfThenElseZero(broken, s.jc_loop);
    h.tf = sel(inter, h.tf, zero3());
    h.rt = sel(inter, h.rt, zero3());
    h.kp = lw::IfThenElseZero(inter, h.kp);
    h.flags = lw::IfThenElseZero(lw::RebindMask(DU(), inter), h.flags);
    h.root = lw::IfThenElseZero(inter, root);
    return o;
}

template <LawKind K>
HWY_INLINE Out law(const Uni& u, const In& s, Hist& h) {
    if constexpr (K == LawKind::Hertz) return law_hertz(u, s, h);
    else if constexpr (K == LawKind::Jkr) return law_jkr(u, s, h);
    else if constexpr (K == LawKind::Dmt) return law_dmt(u, s, h);
    else return law_distance(u, s, h);
}
template <LawKind K>
HWY_INLINE Out law_soa(const Uni& u, const In& s, Hist& h) {
    if constexpr (K == LawKind::Distance) return law_distance_any(u, s, h);
    else return law<K>(u, s, h);
}

// ---------------------------------------------------------------------------------------------- SoA entry
// a bundle from contiguous doubles (p[0 .. kB)), and the first nv lanes of a bundle back
HWY_INLINE V load_b(const double* p) { V r; YE_EACH(r.p[q] = hn::LoadU(DD(), p + q * kL)) return r; }
HWY_INLINE void store_b(const V& v, double* p, size_t nv) {
    const DD d;
    for (int q = 0; q < kN; ++q) {
        const size_t base = static_cast<size_t>(q) * kL;
        if (nv >= base + kL) hn::StoreU(v.p[q], d, p + base);
        else if (nv > base) hn::BlendedStore(v.p[q], hn::FirstN(d, nv - base), d, p + base);
    }
}

template <LawKind K>
void soa_kind(const LawUniform& lu, size_t n, const StateSoA& S, const HistSoA& hin, const HistSoA& hout, const OutSoA& O) {
    const Uni u = make_uni(lu);
    for (size_t i = 0; i < n; i += kB) {
        const size_t nv = n - i < kB ? n - i : kB;
        // tails: copy the inputs into padded lane buffers (the last contact repeated)
        HWY_ALIGN double buf[38][kB];  // state 0..21, history 22..30, JKR constants 31..37
        const double* src[22] = {S.nx, S.ny, S.nz, S.overlap, S.vx, S.vy, S.vz, S.wix, S.wiy, S.wiz, S.wjx,
                                 S.wjy, S.wjz, S.lever_i, S.lever_j, S.radius, S.mass, S.inv_inertia_i,
                                 S.inv_inertia_j, S.rolling_inertia, S.mean_radius, S.reference_mass};
        const double* hsrc[9] = {hin.tx, hin.ty, hin.tz, hin.rx, hin.ry, hin.rz,
                                 reinterpret_cast<const double*>(hin.flags), hin.root, hin.kprev};
        const double* a[22];
        const double* hh[9];
        for (int f = 0; f < 31; ++f) {
            const double* p = f < 22 ? src[f] : hsrc[f - 22];
            const double* q = p + i;
            if (nv != kB) {
                for (size_t l = 0; l < kB; ++l) buf[f][l] = p[i + (l < nv ? l : nv - 1)];
                q = buf[f];
            }
            (f < 22 ? a[f] : hh[f - 22]) = q;
        }
        In s;
        s.n = {load_b(a[0]), load_b(a[1]), load_b(a[2])};
        s.ov = load_b(a[3]);
        s.rv = {load_b(a[4]), load_b(a[5]), load_b(a[6])};
        s.wi = {load_b(a[7]), load_b(a[8]), load_b(a[9])};
        s.wj = {load_b(a[10]), load_b(a[11]), load_b(a[12])};
        s.li = load_b(a[13]);
        s.lj = load_b(a[14]);
        s.R = load_b(a[15]);
        s.m = load_b(a[16]);
        s.iii = load_b(a[17]);
        s.iij = load_b(a[18]);
        s.Ir = load_b(a[19]);
        s.Rm = load_b(a[20]);
        s.mref = load_b(a[21]);
        if constexpr (K == LawKind::Jkr) {
            for (size_t l = 0; l < kB; ++l) {
                const contact::JkrConstants& c = S.jkr[i + (l < nv ? l : nv - 1)];
                buf[31][l] = c.scales.contact_radius;
                buf[32][l] = c.scales.overlap;
                buf[33][l] = c.scales.force;
                buf[34][l] = c.delta_c;
                buf[35][l] = c.break_overlap;
                buf[36][l] = c.loop_energy;
                buf[37][l] = c.pulloff_force;
            }
            s.jc_radius = load_b(buf[31]);
            s.jc_overlap = load_b(buf[32]);
            s.jc_force = load_b(buf[33]);
            s.jc_dc = load_b(buf[34]);
            s.jc_break = load_b(buf[35]);
            s.jc_loop = load_b(buf[36]);
            s.jc_pulloff = load_b(buf[37]);
        }
        Hist h;
        h.tf = {load_b(hh[0]), load_b(hh[1]), load_b(hh[2])};
        h.rt = {load_b(hh[3]), load_b(hh[4]), load_b(hh[5])};
        h.flags = lw::BitCast(DU(), load_b(hh[6]));
        h.root = load_b(hh[7]);
        h.kp = load_b(hh[8]);
        const Out o = law_soa<K>(u, s, h);
        double* dst[15] = {O.fx, O.fy, O.fz, O.tix, O.tiy, O.tiz, O.tjx, O.tjy, O.tjz, O.fn, O.el, O.dd, O.fd, O.rd, O.ad};
        const V vals[15] = {o.f.x, o.f.y, o.f.z, o.ti.x, o.ti.y, o.ti.z, o.tj.x, o.tj.y, o.tj.z, o.fn, o.el, o.dd, o.fd, o.rd, o.ad};
        double* hdst[9] = {hout.tx, hout.ty, hout.tz, hout.rx, hout.ry, hout.rz, reinterpret_cast<double*>(hout.flags),
                           hout.root, hout.kprev};
        const V hvals[9] = {h.tf.x, h.tf.y, h.tf.z, h.rt.x, h.rt.y, h.rt.z, lw::BitCast(DD(), h.flags), h.root, h.kp};
        for (int f = 0; f < 15; ++f) store_b(vals[f], dst[f] + i, nv);
        for (int f = 0; f < 9; ++f) store_b(hvals[f], hdst[f] + i, nv);
    }
}

void EvaluateSoa(const LawUniform& lu, size_t n, const StateSoA& S, const HistSoA& hin, const HistSoA& hout,
                 const OutSoA& O) {
    switch (law_kind(*lu.pp, S.jkr != nullptr)) {
        case LawKind::Hertz: soa_kind<LawKind::Hertz>(lu, n, S, hin, hout, O); return;
        case LawKind::Jkr: soa_kind<LawKind::Jkr>(lu, n, S, hin, hout, O); return;
        case LawKind::Dmt: soa_kind<LawKind::Dmt>(lu, n, S, hin, hout, O); return;
        case LawKind::Distance: soa_kind<LawKind::Distance>(lu, n, S, hin, hout, O); return;
        case LawKind::Scalar: break;
    }
    // not on the lanes: the scalar law, contact by contact
    for (size_t i = 0; i < n; ++i) {
        contact::ContactState cs;
        cs.normal = Vec3{S.nx[i], S.ny[i], S.nz[i]};
        cs.overlap = S.overlap[i];
        cs.rel_velocity = Vec3{S.vx[i], S.vy[i], S.vz[i]};
        cs.omega_i = Vec3{S.wix[i], S.wiy[i], S.wiz[i]};
        cs.omega_j = Vec3{S.wjx[i], S.wjy[i], S.wjz[i]};
        cs.lever_i = S.lever_i[i];
        cs.lever_j = S.lever_j[i];
        cs.effective_radius = S.radius[i];
        cs.effective_mass = S.mass[i];
        cs.inv_inertia_i = S.inv_inertia_i[i];
        cs.inv_inertia_j = S.inv_inertia_j[i];
        cs.rolling_inertia = S.rolling_inertia[i];
        cs.mean_radius = S.mean_radius[i];
        cs.dt = lu.dt;
        cs.reference_mass = S.reference_mass[i];
        cs.gravity_magnitude = lu.gravity_magnitude;
        cs.jkr = S.jkr ? S.jkr + i : nullptr;
        cs.want_energy = lu.want_energy;
        contact::ContactHistory h;
        h.tangential_force = Vec3{hin.tx[i], hin.ty[i], hin.tz[i]};
        h.rolling_torque = Vec3{hin.rx[i], hin.ry[i], hin.rz[i]};
        h.flags = static_cast<unsigned>(hin.flags[i]);
        h.jkr_root = static_cast<float>(hin.root[i]);
        h.tangential_stiffness_prev = hin.kprev[i];
        contact::ContactOutput o;
        scalar_contact(lu, cs, h, o, false);
        O.fx[i] = o.force_i.x; O.fy[i] = o.force_i.y; O.fz[i] = o.force_i.z;
        O.tix[i] = o.torque_i.x; O.tiy[i] = o.torque_i.y; O.tiz[i] = o.torque_i.z;
        O.tjx[i] = o.torque_j.x; O.tjy[i] = o.torque_j.y; O.tjz[i] = o.torque_j.z;
        O.fn[i] = o.normal_force;
        O.el[i] = o.elastic_energy; O.dd[i] = o.damping_dissipated; O.fd[i] = o.friction_dissipated;
        O.rd[i] = o.rolling_dissipated; O.ad[i] = o.adhesion_dissipated;
        hout.tx[i] = h.tangential_force.x; hout.ty[i] = h.tangential_force.y; hout.tz[i] = h.tangential_force.z;
        hout.rx[i] = h.rolling_torque.x; hout.ry[i] = h.rolling_torque.y; hout.rz[i] = h.rolling_torque.z;
        hout.flags[i] = h.flags;
        hout.root[i] = static_cast<double>(h.jkr_root);
        hout.kprev[i] = h.tangential_stiffness_prev;
    }
}

// ---------------------------------------------------------------------------------------------- the pass
// No hardware gathers (a 4-lane vgatherqpd costs tens of cycles on CPUs with the gather-data-sampling
// microcode fix): each lane's row of four doubles is loaded as one vector and the rows are transposed in
// registers (4 x 4 blocks; two blocks combined for 8 lanes, 2 x 2 for 2 lanes).
#undef YE_SIMD_256
#undef YE_SIMD_512
#if HWY_TARGET == HWY_AVX2 || HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
#define YE_SIMD_256 1  // 256-bit vectors exist (a row of four doubles is one vector)
#else
#define YE_SIMD_256 0
#endif
#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
#define YE_SIMD_512 1  // 8 lanes: two 4 x 4 blocks
#else
#define YE_SIMD_512 0
#endif

#if YE_SIMD_256
// 4 x 4 transpose of rows r0..r3 (256-bit vectors): f[c] = column c
template <class D4V>
HWY_INLINE void transpose4(const hn::Full256<double> d, const D4V& r0, const D4V& r1, const D4V& r2, const D4V& r3,
                           D4V& f0, D4V& f1, D4V& f2, D4V& f3) {
    const D4V t0 = hn::InterleaveLower(d, r0, r1), t1 = hn::InterleaveUpper(d, r0, r1);
    const D4V t2 = hn::InterleaveLower(d, r2, r3), t3 = hn::InterleaveUpper(d, r2, r3);
    f0 = hn::ConcatLowerLower(d, t2, t0);
    f1 = hn::ConcatLowerLower(d, t3, t1);
    f2 = hn::ConcatUpperUpper(d, t2, t0);
    f3 = hn::ConcatUpperUpper(d, t3, t1);
}
#endif

// The four doubles at r[l] + off (l = 0 .. kL-1) as four hardware vectors: f0[l] = r[l][off + 0], ...
HWY_INLINE void load_rows(const double* const* r, size_t off, VR& f0, VR& f1, VR& f2, VR& f3) {
    const DD d;
#if HWY_TARGET == HWY_SCALAR
    f0 = hn::Set(d, r[0][off + 0]);
    f1 = hn::Set(d, r[0][off + 1]);
    f2 = hn::Set(d, r[0][off + 2]);
    f3 = hn::Set(d, r[0][off + 3]);
#elif YE_SIMD_512
    const hn::Full256<double> d4;
    using V4 = hn::Vec<hn::Full256<double>>;
    V4 l0, l1, l2, l3, h0, h1, h2, h3;
    transpose4(d4, hn::LoadU(d4, r[0] + off), hn::LoadU(d4, r[1] + off), hn::LoadU(d4, r[2] + off),
               hn::LoadU(d4, r[3] + off), l0, l1, l2, l3);
    transpose4(d4, hn::LoadU(d4, r[4] + off), hn::LoadU(d4, r[5] + off), hn::LoadU(d4, r[6] + off),
               hn::LoadU(d4, r[7] + off), h0, h1, h2, h3);
    f0 = hn::Combine(d, h0, l0);
    f1 = hn::Combine(d, h1, l1);
    f2 = hn::Combine(d, h2, l2);
    f3 = hn::Combine(d, h3, l3);
#elif YE_SIMD_256
    transpose4(d, hn::LoadU(d, r[0] + off), hn::LoadU(d, r[1] + off), hn::LoadU(d, r[2] + off), hn::LoadU(d, r[3] + off),
               f0, f1, f2, f3);
#else
    static_assert(kL == 2, "128-bit target");
    const VR a0 = hn::LoadU(d, r[0] + off), a1 = hn::LoadU(d, r[1] + off);
    const VR b0 = hn::LoadU(d, r[0] + off + 2), b1 = hn::LoadU(d, r[1] + off + 2);
    f0 = hn::InterleaveLower(d, a0, a1);
    f1 = hn::InterleaveUpper(d, a0, a1);
    f2 = hn::InterleaveLower(d, b0, b1);
    f3 = hn::InterleaveUpper(d, b0, b1);
#endif
}
// the same into part q of four bundles, from the rows r[q kL ..]
HWY_INLINE void load_rows_b(const double* const* r, size_t off, V& f0, V& f1, V& f2, V& f3) {
    YE_EACH(load_rows(r + q * kL, off, f0.p[q], f1.p[q], f2.p[q], f3.p[q]))
}

// The inverse: lane l of f0..f3 stored as the four doubles at r[l] + off, for l < nv.
HWY_INLINE void store_rows(const VR& f0, const VR& f1, const VR& f2, const VR& f3, double* const* r, size_t off, size_t nv) {
    const DD d;
#if HWY_TARGET == HWY_SCALAR
    (void)d;
    if (nv == 0) return;
    r[0][off + 0] = hn::GetLane(f0);
    r[0][off + 1] = hn::GetLane(f1);
    r[0][off + 2] = hn::GetLane(f2);
    r[0][off + 3] = hn::GetLane(f3);
#elif YE_SIMD_512
    (void)d;
    const hn::Full256<double> d4;
    hn::Vec<hn::Full256<double>> a, b, c, e;
    transpose4(d4, hn::LowerHalf(d4, f0), hn::LowerHalf(d4, f1), hn::LowerHalf(d4, f2), hn::LowerHalf(d4, f3), a, b, c, e);
    if (nv > 0) hn::StoreU(a, d4, r[0] + off);
    if (nv > 1) hn::StoreU(b, d4, r[1] + off);
    if (nv > 2) hn::StoreU(c, d4, r[2] + off);
    if (nv > 3) hn::StoreU(e, d4, r[3] + off);
    if (nv > 4) {
        transpose4(d4, hn::UpperHalf(d4, f0), hn::UpperHalf(d4, f1), hn::UpperHalf(d4, f2), hn::UpperHalf(d4, f3), a, b, c, e);
        hn::StoreU(a, d4, r[4] + off);
        if (nv > 5) hn::StoreU(b, d4, r[5] + off);
        if (nv > 6) hn::StoreU(c, d4, r[6] + off);
        if (nv > 7) hn::StoreU(e, d4, r[7] + off);
    }
#elif YE_SIMD_256
    VR a, b, c, e;
    transpose4(d, f0, f1, f2, f3, a, b, c, e);
    if (nv > 0) hn::StoreU(a, d, r[0] + off);
    if (nv > 1) hn::StoreU(b, d, r[1] + off);
    if (nv > 2) hn::StoreU(c, d, r[2] + off);
    if (nv > 3) hn::StoreU(e, d, r[3] + off);
#else
    if (nv > 0) {
        hn::StoreU(hn::InterleaveLower(d, f0, f1), d, r[0] + off);
        hn::StoreU(hn::InterleaveLower(d, f2, f3), d, r[0] + off + 2);
    }
    if (nv > 1) {
        hn::StoreU(hn::InterleaveUpper(d, f0, f1), d, r[1] + off);
        hn::StoreU(hn::InterleaveUpper(d, f2, f3), d, r[1] + off + 2);
    }
#endif
}
HWY_INLINE void store_rows_b(const V& f0, const V& f1, const V& f2, const V& f3, double* const* r, size_t off, size_t nv) {
    for (int q = 0; q < kN; ++q) {
        const size_t base = static_cast<size_t>(q) * kL;
        if (nv > base) store_rows(f0.p[q], f1.p[q], f2.p[q], f3.p[q], r + base, off, nv - base < kL ? nv - base : kL);
    }
}

constexpr uint64_t kLow32 = 0xffffffffu;

// (one hardware vector at a time: the narrow phase is short and has no long chain)
size_t Narrow(const PairPass& p, size_t k0, size_t k1, bool with_attached, uint64_t* eval, bool split_gap,
              uint64_t* touch, uint64_t* gap, size_t* n_gap) {
    const DD d;
    const DU du;
    const DI di;
    const bool cut_from_radii = p.cut2 == nullptr;  // no adhesion: the cut-off is r_i + r_j
    size_t ne = 0, nt = 0, ng = 0;
    const hn::Rebind<int32_t, DD> d32;
    const VUR att = hn::Set(du, uint64_t{kAttached});
    for (size_t k = k0; k < k1; k += kL) {
        const size_t nv = k1 - k < kL ? k1 - k : kL;
        const bool dense = nv == kL;
        const double* ri[kL];
        const double* rj[kL];
        HWY_ALIGN double cb[kL];
        HWY_ALIGN int64_t pb[kL], kb[kL];
        HWY_ALIGN uint64_t fb[kL];
        for (size_t l = 0; l < kL; ++l) {
            const size_t q = k + (l < nv ? l : 0);
            const uint64_t e = p.ij[q];
            ri[l] = p.sph + kSphStride * (e & kLow32);
            rj[l] = p.sph + kSphStride * (e >> 32);
            if (!dense) {
                if (!cut_from_radii) cb[l] = p.cut2[q];
                pb[l] = p.slot_prev[q];
                kb[l] = static_cast<int64_t>(q);
            }
            if (with_attached) fb[l] = p.hist[q].flags;
        }
        VR xi, yi, zi, radi, xj, yj, zj, radj;
        load_rows(ri, 0, xi, yi, zi, radi);
        load_rows(rj, 0, xj, yj, zj, radj);
        const VR dx = xi - xj, dy = yi - yj, dz = zi - zj;
        const VR dist2 = dx * dx + dy * dy + dz * dz;  // norm2's order
        VR cut;
        VI prev;
        if (cut_from_radii) {
            const VR rs = radi + radj;
            cut = rs * rs;  // PairConst::cut2 = cut * cut, cut = r_i + r_j
        }
        if (dense) {
            if (!cut_from_radii) cut = hn::LoadU(d, p.cut2 + k);
            prev = hn::PromoteTo(di, hn::LoadU(d32, p.slot_prev + k));
        } else {
            if (!cut_from_radii) cut = hn::Load(d, cb);
            prev = hn::Load(di, pb);
        }
        MR ev = hn::Not(dist2 >= cut);
        if (with_attached) ev = hn::Or(ev, hn::RebindMask(d, hn::TestBit(hn::Load(du, fb), att)));
        if (nv != kL) ev = hn::And(ev, hn::FirstN(d, nv));
        // evaluated in the last pass, not now: left contact, its history is cleared once
        MR leaving = hn::AndNot(ev, hn::RebindMask(d, prev != hn::Zero(di)));
        if (nv != kL) leaving = hn::And(leaving, hn::FirstN(d, nv));
        if (HWY_UNLIKELY(!hn::AllFalse(d, leaving))) {
            HWY_ALIGN double lv[kL];
            hn::Store(hn::IfThenElseZero(leaving, hn::Set(d, 1.0)), d, lv);
            for (size_t l = 0; l < nv; ++l)
                if (lv[l] != 0.0) p.hist[k + l] = contact::ContactHistory{};
        }
        const VUR key = dense ? hn::BitCast(du, hn::Iota(di, static_cast<int64_t>(k))) : hn::BitCast(du, hn::Load(di, kb));
        ne += hn::CompressStore(key, hn::RebindMask(du, ev), du, eval + ne);
        if (split_gap) {
            const MR g = hn::And(ev, hn::Not((radi + radj) - hn::Sqrt(dist2) > hn::Zero(d)));  // scalar: !(rs - dist > 0.0)
            ng += hn::CompressStore(key, hn::RebindMask(du, g), du, gap + ng);
            nt += hn::CompressStore(key, hn::RebindMask(du, hn::AndNot(g, ev)), du, touch + nt);
        }
    }
    if (n_gap) *n_gap = ng;
    return ne;
}

// Row pointers of one bundle of keys.
struct LaneRows {
    const double *si[kB], *sj[kB];  // packed sphere rows
    const double* pc[kB];           // PairConst rows
    double* h[kB];                  // history rows (in place)
    const double* jk[kB];           // JKR constants
};

HWY_INLINE void lane_rows(const PairPass& p, const uint64_t* keys, size_t nv, bool jkr, LaneRows& r) {
    for (size_t l = 0; l < kB; ++l) {
        const uint64_t k = keys[l < nv ? l : 0];
        const uint64_t e = p.ij[k];
        r.si[l] = p.sph + kSphStride * (e & kLow32);
        r.sj[l] = p.sph + kSphStride * (e >> 32);
        r.pc[l] = p.pc + kPcStride * k;
        r.h[l] = reinterpret_cast<double*>(p.hist + k);
        if (jkr) r.jk[l] = reinterpret_cast<const double*>(p.jkr + k);
    }
}

// ContactHistory's 64-bit word at byte 48: flags (low 32 bits) | jkr_root's float bits (high 32 bits)
HWY_INLINE VR root_of(const VUR& word) {
    const DD d;
#if HWY_TARGET == HWY_SCALAR
    const uint32_t b = static_cast<uint32_t>(hn::GetLane(word) >> 32);
    float f;
    std::memcpy(&f, &b, sizeof f);
    return hn::Set(d, static_cast<double>(f));
#else
    const hn::Rebind<uint32_t, DD> du32;
    return hn::PromoteTo(d, hn::BitCast(DF(), hn::TruncateTo(du32, hn::ShiftRight<32>(word))));
#endif
}
HWY_INLINE VUR with_root(const VUR& word, const VR& root) {
    const DU du;
    const VUR low = hn::And(word, hn::Set(du, uint64_t{kLow32}));
#if HWY_TARGET == HWY_SCALAR
    const float f = static_cast<float>(hn::GetLane(root));
    uint32_t b;
    std::memcpy(&b, &f, sizeof b);
    return hn::Or(low, hn::Set(du, static_cast<uint64_t>(b) << 32));
#else
    const hn::Rebind<uint32_t, DD> du32;
    const VUR bits = hn::PromoteTo(du, hn::BitCast(du32, hn::DemoteTo(DF(), root)));
    return hn::Or(low, hn::ShiftLeft<32>(bits));
#endif
}

// One bundle of keys: the contact state as the engine's scalar loop builds it, and the histories.
template <LawKind K>
HWY_INLINE void load_state(const Uni& u, const LaneRows& r, In& s, Hist& h, V& ri, V& rj) {
    V xi, yi, zi, xj, yj, zj, vix, viy, viz, vjx, vjy, vjz, roll_i, roll_j, R, m, cut2, mref;
    load_rows_b(r.si, 0, xi, yi, zi, ri);
    load_rows_b(r.sj, 0, xj, yj, zj, rj);
    const V3 dv = V3{xi, yi, zi} - V3{xj, yj, zj};
    const V dist2 = norm2(dv);
    const V rs = ri + rj;
    const V dist = lw::Sqrt(dist2);
    const V inv = set(1.0) / dist;
    s.n = inv * dv;
    s.ov = rs - dist;
    s.li = ri - set(0.5) * s.ov;
    s.lj = rj - set(0.5) * s.ov;
    load_rows_b(r.si, 4, vix, viy, viz, s.iii);
    load_rows_b(r.sj, 4, vjx, vjy, vjz, s.iij);
    load_rows_b(r.si, 8, s.wi.x, s.wi.y, s.wi.z, roll_i);
    load_rows_b(r.sj, 8, s.wj.x, s.wj.y, s.wj.z, roll_j);
    const V3 ci = V3{vix, viy, viz} + cross(s.wi, lw::Neg(s.li) * s.n);
    const V3 cj = V3{vjx, vjy, vjz} + cross(s.wj, s.lj * s.n);
    s.rv = ci - cj;
    load_rows_b(r.pc, 0, R, m, cut2, mref);
    s.R = R;
    s.m = m;
    s.mref = mref;
    s.Ir = u.roll != contact::RollingModel::None ? roll_i * roll_j / (roll_i + roll_j) : zero();
    s.Rm = set(0.5) * (ri + rj);
    if constexpr (K == LawKind::Jkr) {
        V dc2;
        load_rows_b(r.jk, 0, s.jc_radius, s.jc_overlap, s.jc_force, s.jc_dc);
        load_rows_b(r.jk, 3, dc2, s.jc_break, s.jc_loop, s.jc_pulloff);
    }
    // every history field is carried (a field the law does not touch keeps its value, as in the scalar history);
    // h.flags holds the whole word (flags | root bits), h.root the root as a double (JKR)
    V word;
    load_rows_b(const_cast<const double* const*>(r.h), 0, h.tf.x, h.tf.y, h.tf.z, h.rt.x);
    load_rows_b(const_cast<const double* const*>(r.h), 4, h.rt.y, h.rt.z, word, h.kp);
    h.flags = lw::BitCast(DU(), word);
    if constexpr (K == LawKind::Jkr) {
        YE_EACH(h.root.p[q] = root_of(h.flags.p[q]))
    } else {
        h.root = zero();
    }
}

// the history back in place; JKR: the word's root bits from h.root (the other laws leave them as read)
template <LawKind K>
HWY_INLINE void store_hist(const Hist& h, const LaneRows& r, size_t nv) {
    VU word = h.flags;
    if constexpr (K == LawKind::Jkr) {
        YE_EACH(word.p[q] = with_root(h.flags.p[q], h.root.p[q]))
    }
    store_rows_b(h.tf.x, h.tf.y, h.tf.z, h.rt.x, r.h, 0, nv);
    store_rows_b(h.rt.y, h.rt.z, lw::BitCast(DD(), word), h.kp, r.h, 4, nv);
}

HWY_INLINE void store3(const V3& v, Vec3* p, size_t nv) {
    const DD d;
    for (int q = 0; q < kN; ++q) {
        const size_t base = static_cast<size_t>(q) * kL;
        if (nv <= base) break;
        double* dst = reinterpret_cast<double*>(p + base);
        if (nv >= base + kL) {
            hn::StoreInterleaved3(v.x.p[q], v.y.p[q], v.z.p[q], d, dst);
        } else {
            HWY_ALIGN double b[3 * kL];
            hn::StoreInterleaved3(v.x.p[q], v.y.p[q], v.z.p[q], d, b);
            std::memcpy(dst, b, (nv - base) * sizeof(Vec3));
        }
    }
}

template <LawKind K, bool kEnergy>
long law_pairs_kind(const LawUniform& lu, const PairPass& p, const uint64_t* keys, size_t n, int32_t slot0,
                    const BlockEnergy& e, double lim) {
    Uni u = make_uni(lu);
    u.want_energy = kEnergy;
    long bad = -1;
    for (size_t b = 0; b < n; b += kB) {
        const size_t nv = n - b < kB ? n - b : kB;
        const int32_t s0 = slot0 + static_cast<int32_t>(b);
        LaneRows r;
        lane_rows(p, keys + b, nv, K == LawKind::Jkr, r);
        In s;
        Hist h;
        V ri, rj;
        load_state<K>(u, r, s, h, ri, rj);
        const Out o = law<K>(u, s, h);
        // overlap guard: cs.overlap > lim * std::min(hi.radius, hj.radius)
        const M over = s.ov > set(lim) * lw::IfThenElse(rj < ri, rj, ri);
        if (HWY_UNLIKELY(!lw::AllFalse(DD(), over))) {
            HWY_ALIGN double om[kB];
            const V ov1 = lw::IfThenElseZero(over, set(1.0));
            YE_EACH(hn::Store(ov1.p[q], DD(), om + q * kL))
            for (size_t l = 0; l < nv; ++l) {
                const long k = static_cast<long>(keys[b + l]);
                if (om[l] != 0.0 && (bad < 0 || k < bad)) bad = k;
            }
        }
        store3(o.f, p.f + s0, nv);
        store3(o.ti, p.ti + s0, nv);
        store3(o.tj, p.tj + s0, nv);
        if (kEnergy) {  // the export records (normal, overlap, normal force): energy passes only
            store3(s.n, p.normal + s0, nv);
            store_b(s.ov, p.overlap + s0, nv);
            store_b(o.fn, p.fn + s0, nv);
        }
        store_hist<K>(h, r, nv);
        if (kEnergy) store_b(o.el, e.el + b, nv);
        store_b(o.dd, e.dd + b, nv);
        store_b(o.fd, e.fd + b, nv);
        store_b(o.rd, e.rd + b, nv);
        if constexpr (K == LawKind::Jkr) store_b(o.ad, e.ad + b, nv);
    }
    return bad;
}

// The attraction across the gap of near-list adhesive-distance pairs (the engine's near_gap_pair).
template <bool kEnergy>
void gap_pairs(const LawUniform& lu, const PairPass& p, const uint64_t* keys, size_t n, int32_t slot0,
               const BlockEnergy& e) {
    const Uni u = make_uni(lu);
    for (size_t b = 0; b < n; b += kB) {
        const size_t nv = n - b < kB ? n - b : kB;
        const int32_t s0 = slot0 + static_cast<int32_t>(b);
        LaneRows r;
        lane_rows(p, keys + b, nv, false, r);
        V xi, yi, zi, ri, xj, yj, zj, rj, R, m, cut2, mref;
        load_rows_b(r.si, 0, xi, yi, zi, ri);
        load_rows_b(r.sj, 0, xj, yj, zj, rj);
        load_rows_b(r.pc, 0, R, m, cut2, mref);
        const V3 dv = V3{xi, yi, zi} - V3{xj, yj, zj};
        const V dist = lw::Sqrt(norm2(dv));
        const V ov = (ri + rj) - dist;
        // distance_gap_attraction(p.adhesion, E, pc.radius, rs - dist, pc.reference_mass, g, &ua)
        const M in_range = lw::Neg(ov) < u.da;
        V fa, ua;
        if (u.adh == contact::AdhesionModel::Constant) {
            fa = lw::IfThenElseZero(in_range, u.frac * mref * u.g);
            ua = lw::Neg(fa) * (u.da + ov);
        } else {
            const V kref = u.e43 * lw::Sqrt(R * u.da);
            const V kc = u.frac * kref;
            fa = lw::IfThenElseZero(in_range, lw::IfThenElse(ov >= zero(), kc * u.da, kc * (u.da + ov)));
            const V sg = u.da + ov;
            ua = lw::IfThenElseZero(in_range, lw::IfThenElse(ov >= zero(), set(-0.5) * kc * u.da * u.da - kc * u.da * ov,
                                                             set(-0.5) * kc * sg * sg));
        }
        const V3 nrm = (set(1.0) / dist) * dv;
        const V fn = zero() - fa;
        store3(fn * nrm, p.f + s0, nv);
        store3(zero3(), p.ti + s0, nv);
        store3(zero3(), p.tj + s0, nv);
        if (kEnergy) {
            store3(nrm, p.normal + s0, nv);
            store_b(ov, p.overlap + s0, nv);
            store_b(fn, p.fn + s0, nv);
        }
        Hist h;  // near_gap_pair: the history cleared (ContactHistory{})
        h.tf = h.rt = zero3();
        h.flags = lw::Zero(DU());
        h.root = zero();
        h.kp = zero();
        store_hist<LawKind::Jkr>(h, r, nv);
        if (kEnergy) store_b(ua, e.el + b, nv);
        store_b(zero(), e.dd + b, nv);
        store_b(zero(), e.fd + b, nv);
        store_b(zero(), e.rd + b, nv);
    }
}

long LawPairs(const LawUniform& lu, LawKind kind, bool gap, const PairPass& p, const uint64_t* keys, size_t n,
              int32_t slot0, const BlockEnergy& e, double lim) {
    if (n == 0) return -1;
    const bool en = lu.want_energy;
    if (gap) {
        if (en) gap_pairs<true>(lu, p, keys, n, slot0, e);
        else gap_pairs<false>(lu, p, keys, n, slot0, e);
        return -1;
    }
    switch (kind) {
        case LawKind::Hertz:
            return en ? law_pairs_kind<LawKind::Hertz, true>(lu, p, keys, n, slot0, e, lim)
                      : law_pairs_kind<LawKind::Hertz, false>(lu, p, keys, n, slot0, e, lim);
        case LawKind::Jkr:
            return en ? law_pairs_kind<LawKind::Jkr, true>(lu, p, keys, n, slot0, e, lim)
                      : law_pairs_kind<LawKind::Jkr, false>(lu, p, keys, n, slot0, e, lim);
        case LawKind::Dmt:
            return en ? law_pairs_kind<LawKind::Dmt, true>(lu, p, keys, n, slot0, e, lim)
                      : law_pairs_kind<LawKind::Dmt, false>(lu, p, keys, n, slot0, e, lim);
        case LawKind::Distance:
            return en ? law_pairs_kind<LawKind::Distance, true>(lu, p, keys, n, slot0, e, lim)
                      : law_pairs_kind<LawKind::Distance, false>(lu, p, keys, n, slot0, e, lim);
        case LawKind::Scalar: break;
    }
    return -2;  // the engine evaluates LawKind::Scalar itself
}

size_t Lanes() { return hn::Lanes(DD()); }  // of one hardware vector

}  // namespace HWY_NAMESPACE
}  // namespace yadeext::engine::simd
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace yadeext::engine::simd {

HWY_EXPORT(EvaluateSoa);
HWY_EXPORT(Narrow);
HWY_EXPORT(LawPairs);
HWY_EXPORT(Lanes);

double jkr_cold_solve(double e) { return contact::jkr_solve_excess(e); }

void scalar_contact(const LawUniform& u, const contact::ContactState& cs, contact::ContactHistory& h,
                    contact::ContactOutput& o, bool distance_fast) {
    o = distance_fast ? contact::evaluate_contact_distance_fast(*u.pp, cs, h) : contact::evaluate_contact(*u.pp, cs, h);
}

LawKind law_kind(const contact::PairParams& pp, bool jkr_constants) {
    switch (pp.adhesion.model) {
        case contact::AdhesionModel::None: return LawKind::Hertz;
        case contact::AdhesionModel::Jkr:
            return jkr_constants && pp.adhesion.work_of_adhesion > 0.0 ? LawKind::Jkr : LawKind::Scalar;
        case contact::AdhesionModel::Dmt: return LawKind::Dmt;
        case contact::AdhesionModel::Constant:
        case contact::AdhesionModel::Linear: return LawKind::Distance;
    }
    return LawKind::Scalar;
}

void evaluate_soa(const LawUniform& u, size_t n, const StateSoA& s, const HistSoA& hin, const HistSoA& hout,
                  const OutSoA& o) {
    HWY_DYNAMIC_DISPATCH(EvaluateSoa)(u, n, s, hin, hout, o);
}

size_t narrow(const PairPass& p, size_t k0, size_t k1, bool with_attached, uint64_t* eval, bool split_gap,
              uint64_t* touch, uint64_t* gap, size_t* n_gap) {
    return HWY_DYNAMIC_DISPATCH(Narrow)(p, k0, k1, with_attached, eval, split_gap, touch, gap, n_gap);
}

long law_pairs(const LawUniform& u, LawKind kind, bool gap, const PairPass& p, const uint64_t* keys, size_t n,
               int32_t slot0, const BlockEnergy& e, double overlap_limit) {
    return HWY_DYNAMIC_DISPATCH(LawPairs)(u, kind, gap, p, keys, n, slot0, e, overlap_limit);
}

size_t lanes() { return HWY_DYNAMIC_DISPATCH(Lanes)(); }

namespace {
int64_t best_of(int64_t targets) { return targets & -targets; }  // lower bit = better target
int64_t g_disabled = 0;  // what set_target disabled
// The targets the dispatch may use. Highway 1.0.3's SupportedTargets() re-detects the CPU and points the
// dispatch at the best detected target (before DisableTargets' mask) as a side effect: the chosen target is
// set again from the masked result after every call.
int64_t supported() {
    const int64_t t = hwy::SupportedTargets();
    hwy::GetChosenTarget().Update(t);
    return t;
}
void apply(int64_t disabled) {
    hwy::DisableTargets(disabled);
    supported();
}
}  // namespace

std::string target() {
    return hwy::TargetName(best_of(supported() & HWY_TARGETS));
}

std::vector<std::string> targets() {
    apply(0);
    std::vector<std::string> out;
    for (int64_t t = supported() & HWY_TARGETS; t != 0; t &= t - 1) out.push_back(hwy::TargetName(best_of(t)));
    apply(g_disabled);
    return out;
}

bool set_target(const std::string& name) {
    g_disabled = 0;
    apply(0);
    if (name.empty() || name == "best") return true;
    for (int64_t all = supported() & HWY_TARGETS; all != 0; all &= all - 1) {
        const int64_t t = best_of(all);
        if (name != hwy::TargetName(t)) continue;
        // every better target (lower bit) disabled: t becomes the best supported one
        g_disabled = t - 1;
        apply(g_disabled);
        return target() == name;
    }
    return false;
}

}  // namespace yadeext::engine::simd
#endif  // HWY_ONCE
