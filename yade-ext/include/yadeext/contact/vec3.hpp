// Minimal 3-vector used by the contact kernels and the engine.
// Plain aggregate so that the kernels compile unchanged for CPU and (later) CUDA.
#pragma once
#include <cmath>

#if defined(__CUDACC__)
#define YE_HD __host__ __device__
#elif defined(__GNUC__)
// Kernels are small and called once per contact per step: always inline them into the loop.
#define YE_HD __attribute__((always_inline))
#else
#define YE_HD
#endif

namespace yadeext {

// Trivially default-constructible (like Eigen's vectors): `Vec3 v;` is uninitialised, `Vec3 v{}` is zero.
// Struct members that must start at zero are declared with `{}`.
struct Vec3 {
    double x, y, z;
};

YE_HD inline Vec3 make_vec3(double x, double y, double z) { return Vec3{x, y, z}; }
YE_HD inline Vec3 operator+(const Vec3& a, const Vec3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
YE_HD inline Vec3 operator-(const Vec3& a, const Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
YE_HD inline Vec3 operator-(const Vec3& a) { return {-a.x, -a.y, -a.z}; }
YE_HD inline Vec3 operator*(double s, const Vec3& a) { return {s * a.x, s * a.y, s * a.z}; }
YE_HD inline Vec3 operator*(const Vec3& a, double s) { return {s * a.x, s * a.y, s * a.z}; }
YE_HD inline Vec3& operator+=(Vec3& a, const Vec3& b) { a.x += b.x; a.y += b.y; a.z += b.z; return a; }
YE_HD inline Vec3& operator-=(Vec3& a, const Vec3& b) { a.x -= b.x; a.y -= b.y; a.z -= b.z; return a; }
YE_HD inline double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
YE_HD inline Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
YE_HD inline double norm2(const Vec3& a) { return dot(a, a); }
YE_HD inline double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }

}  // namespace yadeext
