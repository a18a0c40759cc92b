// The vectorised pass's kick and drift on lanes (yadeext/engine/simd_contacts.hpp, simd::advance), compiled once
// per Highway target like simd_contacts.cpp and dispatched at run time.
//
// Bitwise rule: each lane repeats Engine::kick_terms (free DOFs) and Engine::drift_terms (no diagnostics) and
// rotate_quaternion in engine.cpp, operation for operation and in the same order (the build has
// -ffp-contract=off, so no multiply-add is fused).

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd_advance.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <cstring>

#include "yadeext/engine/simd_contacts.hpp"

HWY_BEFORE_NAMESPACE();
namespace yadeext::engine::simd {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DA = hn::ScalableTag<double>;
using VA = hn::Vec<DA>;

// Lanes(d) spheres whose rows start at the given pointers (Vec3 rows of 3 doubles, quaternions of 4).
HWY_INLINE void advance_lanes(const AdvanceArrays& a, const double* F, const double* T, const double* im,
                              const double* ii, double* X, double* Vv, double* W, double* Q, const double* XB,
                              double* d2) {
    const DA d;
    VA fx, fy, fz, tx, ty, tz, vx, vy, vz, wx, wy, wz, px, py, pz, o0, o1, o2, o3;
    hn::LoadInterleaved3(d, F, fx, fy, fz);
    hn::LoadInterleaved3(d, T, tx, ty, tz);
    hn::LoadInterleaved3(d, Vv, vx, vy, vz);
    hn::LoadInterleaved3(d, W, wx, wy, wz);
    const VA m = hn::LoadU(d, im), j = hn::LoadU(d, ii);
    const VA h = hn::Set(d, a.h), dt = hn::Set(d, a.dt);
    // kick_terms: acc = inv_mass F + g, alpha = inv_inertia T, v += h acc, w += h alpha
    vx = vx + h * (m * fx + hn::Set(d, a.gravity.x));
    vy = vy + h * (m * fy + hn::Set(d, a.gravity.y));
    vz = vz + h * (m * fz + hn::Set(d, a.gravity.z));
    wx = wx + h * (j * tx);
    wy = wy + h * (j * ty);
    wz = wz + h * (j * tz);
    hn::StoreInterleaved3(vx, vy, vz, d, Vv);
    hn::StoreInterleaved3(wx, wy, wz, d, W);
    // drift_terms: x += dt v
    hn::LoadInterleaved3(d, X, px, py, pz);
    px = px + dt * vx;
    py = py + dt * vy;
    pz = pz + dt * vz;
    hn::StoreInterleaved3(px, py, pz, d, X);
    // rotate_quaternion (q unchanged where h2 == 0)
    hn::LoadInterleaved4(d, Q, o0, o1, o2, o3);
    const VA hd = hn::Set(d, 0.5 * a.dt);  // scalar: 0.5 * dt * w.x = (0.5 * dt) * w.x
    const VA hx = hd * wx, hy = hd * wy, hz = hd * wz;
    const VA h2 = hx * hx + hy * hy + hz * hz;
    const VA dw = hn::Set(d, 1.0) - hn::Set(d, 0.5) * h2;
    const VA n1 = hn::Neg(o1), n2 = hn::Neg(o2), n3 = hn::Neg(o3);
    const VA qa = ((dw * o0 + hx * n1) + hy * n2) + hz * n3;
    const VA qb = ((dw * o1 + hx * o0) + hy * o3) + hz * n2;
    const VA qc = ((dw * o2 + hx * n3) + hy * o0) + hz * o1;
    const VA qd = ((dw * o3 + hx * o2) + hy * n1) + hz * o0;
    const VA inv = hn::Set(d, 1.0) / hn::Sqrt(((qa * qa + qb * qb) + qc * qc) + qd * qd);
    const auto still = h2 == hn::Zero(d);
    hn::StoreInterleaved4(hn::IfThenElse(still, o0, qa * inv), hn::IfThenElse(still, o1, qb * inv),
                          hn::IfThenElse(still, o2, qc * inv), hn::IfThenElse(still, o3, qd * inv), d, Q);
    if (XB) {  // the squared displacement since the build, norm2(pos - pos_at_build)
        VA bx, by, bz;
        hn::LoadInterleaved3(d, XB, bx, by, bz);
        const VA dx = px - bx, dy = py - by, dz = pz - bz;
        hn::StoreU(dx * dx + dy * dy + dz * dz, d, d2);
    }
}

void Advance(const AdvanceArrays& a, size_t i0, size_t n, double* d2) {
    const DA d;
    const size_t L = hn::Lanes(d);
    const double* const F = reinterpret_cast<const double*>(a.force);
    const double* const T = reinterpret_cast<const double*>(a.torque);
    double* const X = reinterpret_cast<double*>(a.pos);
    double* const Vv = reinterpret_cast<double*>(a.vel);
    double* const W = reinterpret_cast<double*>(a.angvel);
    const double* const XB = reinterpret_cast<const double*>(a.pos_at_build);
    size_t k = 0;
    for (; k + L <= n; k += L) {
        const size_t i = i0 + k;
        advance_lanes(a, F + 3 * i, T + 3 * i, a.inv_mass + i, a.inv_inertia + i, X + 3 * i, Vv + 3 * i, W + 3 * i,
                      a.orientation + 4 * i, XB ? XB + 3 * i : nullptr, d2 + k);
    }
    if (k == n) return;
    // the tail through padded copies (the last sphere repeated; its extra lanes are discarded)
    constexpr size_t kMax = HWY_MAX_BYTES / sizeof(double);
    HWY_ALIGN double f[3 * kMax], t[3 * kMax], x[3 * kMax], v[3 * kMax], w[3 * kMax], q[4 * kMax], xb[3 * kMax],
        m[kMax], j[kMax], dd[kMax];
    const size_t r = n - k, i = i0 + k;
    for (size_t l = 0; l < L; ++l) {
        const size_t s = i + (l < r ? l : r - 1);
        std::memcpy(f + 3 * l, F + 3 * s, 3 * sizeof(double));
        std::memcpy(t + 3 * l, T + 3 * s, 3 * sizeof(double));
        std::memcpy(x + 3 * l, X + 3 * s, 3 * sizeof(double));
        std::memcpy(v + 3 * l, Vv + 3 * s, 3 * sizeof(double));
        std::memcpy(w + 3 * l, W + 3 * s, 3 * sizeof(double));
        std::memcpy(q + 4 * l, a.orientation + 4 * s, 4 * sizeof(double));
        if (XB) std::memcpy(xb + 3 * l, XB + 3 * s, 3 * sizeof(double));
        m[l] = a.inv_mass[s];
        j[l] = a.inv_inertia[s];
    }
    advance_lanes(a, f, t, m, j, x, v, w, q, XB ? xb : nullptr, dd);
    std::memcpy(X + 3 * i, x, 3 * r * sizeof(double));
    std::memcpy(Vv + 3 * i, v, 3 * r * sizeof(double));
    std::memcpy(W + 3 * i, w, 3 * r * sizeof(double));
    std::memcpy(a.orientation + 4 * i, q, 4 * r * sizeof(double));
    if (XB) std::memcpy(d2 + k, dd, r * sizeof(double));
}

}  // namespace HWY_NAMESPACE
}  // namespace yadeext::engine::simd
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace yadeext::engine::simd {
HWY_EXPORT(Advance);
void advance(const AdvanceArrays& a, size_t i0, size_t n, double* d2) { HWY_DYNAMIC_DISPATCH(Advance)(a, i0, n, d2); }
}  // namespace yadeext::engine::simd
#endif  // HWY_ONCE
