// Boost.Python module _meshcheck: topological and geometric checks of a triangle soup (user wall
// meshes, usually from STL) with CGAL's Polygon_mesh_processing. Kept apart from _yadeext so that
// CGAL's headers and compile time stay out of the engine. It only reports; the policy (what is an
// error) is in yadeext/mesh_check.py, and nothing here repairs the caller's mesh.
//
// check(vertices (N,3) float64, triangles (T,3) int64, area_tolerance, self_intersections, max_listed)
// returns a dict (keys documented in docs/meshes.md). Face and vertex numbers are those of the input.
#include <boost/python.hpp>
#include <boost/python/numpy.hpp>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/border.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace bp = boost::python;
namespace np = boost::python::numpy;
namespace PMP = CGAL::Polygon_mesh_processing;

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
using Tri = std::array<std::size_t, 3>;
using Edge = std::pair<std::size_t, std::size_t>;  // (min, max) vertex ids

void translate_invalid(const std::invalid_argument& e) { PyErr_SetString(PyExc_ValueError, e.what()); }

// ---- small helpers for the report
bp::list coords(const std::vector<Point>& pts, std::initializer_list<std::size_t> ids) {
    bp::list out;
    for (std::size_t v : ids) out.append(bp::make_tuple(pts[v].x(), pts[v].y(), pts[v].z()));
    return out;
}
bp::list coords(const std::vector<Point>& pts, const std::vector<std::size_t>& ids) {
    bp::list out;
    for (std::size_t v : ids) out.append(bp::make_tuple(pts[v].x(), pts[v].y(), pts[v].z()));
    return out;
}
bp::tuple tri_tuple(const Tri& t) { return bp::make_tuple(t[0], t[1], t[2]); }

struct UnionFind {
    std::vector<std::size_t> parent;
    explicit UnionFind(std::size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), std::size_t(0)); }
    std::size_t find(std::size_t a) {
        while (parent[a] != a) a = parent[a] = parent[parent[a]];
        return a;
    }
    void unite(std::size_t a, std::size_t b) {
        a = find(a); b = find(b);
        if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
};

// orient_polygon_soup copies its visitor, so this one writes through pointers.
struct OrientVisitor : PMP::Default_orientation_visitor {
    OrientVisitor(std::vector<std::size_t>* r, std::vector<std::pair<std::size_t, std::size_t>>* nm,
                  std::vector<std::pair<std::size_t, std::size_t>>* dup)
        : reversed(r), non_manifold_vertices(nm), duplicated(dup) {}
    std::vector<std::size_t>* reversed;
    std::vector<std::pair<std::size_t, std::size_t>>* non_manifold_vertices;  // (vertex, fans)
    std::vector<std::pair<std::size_t, std::size_t>>* duplicated;             // (original, copy)
    void non_manifold_vertex(std::size_t v, std::size_t n) { non_manifold_vertices->push_back({v, n}); }
    void duplicated_vertex(std::size_t v, std::size_t copy) { duplicated->push_back({v, copy}); }
    void polygon_orientation_reversed(std::size_t p) { reversed->push_back(p); }
};

// Whether two triangles (input vertex ids) really intersect, not just touch along a shared edge or
// at a shared vertex: the same tests as CGAL's internal do_faces_intersect, on input ids (the mesh
// CGAL tests may have split a non-manifold vertex, so it sees touching faces as intersecting).
bool faces_really_intersect(const std::vector<Point>& P, const Tri& a, const Tri& b) {
    int shared = 0, ia = -1, ib = -1;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            if (a[i] == b[j]) { ++shared; ia = i; ib = j; }
    if (shared >= 3) return true;  // same vertex set (a duplicate face) overlaps fully
    if (shared == 2) {
        // shared edge: intersect only if coplanar and folded onto each other
        std::size_t u = 0, v = 0, wa = 0, wb = 0;
        for (int i = 0; i < 3; ++i) {
            bool in_b = a[i] == b[0] || a[i] == b[1] || a[i] == b[2];
            if (!in_b) wa = a[i];
        }
        for (int j = 0; j < 3; ++j) {
            bool in_a = b[j] == a[0] || b[j] == a[1] || b[j] == a[2];
            if (!in_a) wb = b[j];
        }
        bool first = true;
        for (int i = 0; i < 3; ++i)
            if (a[i] != wa) { (first ? u : v) = a[i]; first = false; }
        return CGAL::coplanar(P[u], P[v], P[wa], P[wb]) &&
               CGAL::coplanar_orientation(P[u], P[v], P[wa], P[wb]) == CGAL::POSITIVE;
    }
    const K::Triangle_3 ta(P[a[0]], P[a[1]], P[a[2]]), tb(P[b[0]], P[b[1]], P[b[2]]);
    if (shared == 1) {
        const K::Segment_3 sa(P[a[(ia + 1) % 3]], P[a[(ia + 2) % 3]]);
        const K::Segment_3 sb(P[b[(ib + 1) % 3]], P[b[(ib + 2) % 3]]);
        return CGAL::do_intersect(ta, sb) || CGAL::do_intersect(tb, sa);
    }
    return CGAL::do_intersect(ta, tb);
}

bp::dict check(const bp::object& vertices_in, const bp::object& triangles_in, double area_tolerance,
               bool self_intersections, int max_listed) {
    np::ndarray va = np::from_object(vertices_in, np::dtype::get_builtin<double>(), np::ndarray::CARRAY);
    np::ndarray ta = np::from_object(triangles_in, np::dtype::get_builtin<std::int64_t>(), np::ndarray::CARRAY);
    if (va.get_nd() != 2 || va.shape(1) != 3) throw std::invalid_argument("vertices must have shape (N, 3)");
    if (ta.get_nd() != 2 || ta.shape(1) != 3) throw std::invalid_argument("triangles must have shape (T, 3)");
    if (!(area_tolerance >= 0.0)) throw std::invalid_argument("area_tolerance must be >= 0");
    if (max_listed < 0) throw std::invalid_argument("max_listed must be >= 0");
    const std::size_t nv = static_cast<std::size_t>(va.shape(0)), nt = static_cast<std::size_t>(ta.shape(0));
    const std::size_t listed = static_cast<std::size_t>(max_listed);
    const double* vp = reinterpret_cast<const double*>(va.get_data());
    const std::int64_t* tp = reinterpret_cast<const std::int64_t*>(ta.get_data());

    std::vector<Point> P(nv);
    for (std::size_t i = 0; i < nv; ++i) {
        if (!std::isfinite(vp[3 * i]) || !std::isfinite(vp[3 * i + 1]) || !std::isfinite(vp[3 * i + 2]))
            throw std::invalid_argument("vertex " + std::to_string(i) + " has a non-finite coordinate");
        P[i] = Point(vp[3 * i], vp[3 * i + 1], vp[3 * i + 2]);
    }
    std::vector<Tri> T(nt);
    std::vector<char> used(nv, 0);
    for (std::size_t f = 0; f < nt; ++f)
        for (int k = 0; k < 3; ++k) {
            const std::int64_t v = tp[3 * f + k];
            if (v < 0 || static_cast<std::size_t>(v) >= nv)
                throw std::invalid_argument("triangle " + std::to_string(f) + " refers to vertex " + std::to_string(v) +
                                            ", outside 0.." + std::to_string(nv ? nv - 1 : 0));
            T[f][k] = static_cast<std::size_t>(v);
            used[T[f][k]] = 1;
        }

    bp::dict rep;
    rep["n_vertices"] = nv;
    rep["n_faces"] = nt;
    rep["unused_vertices"] = static_cast<std::size_t>(std::count(used.begin(), used.end(), 0));

    // mesh scale: diagonal of the bounding box of the used vertices
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (std::size_t i = 0; i < nv; ++i)
        if (used[i])
            for (int d = 0; d < 3; ++d) { lo[d] = std::min(lo[d], P[i][d]); hi[d] = std::max(hi[d], P[i][d]); }
    double scale = 0.0;
    if (nt > 0)
        scale = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                          (hi[2] - lo[2]) * (hi[2] - lo[2]));
    const double min_area = area_tolerance * scale * scale;
    rep["scale"] = scale;
    rep["min_area"] = min_area;

    // ---- 1. degenerate faces: repeated vertex index, exactly collinear corners, or area <= min_area
    std::vector<char> bad(nt, 0);
    bp::list degenerate;
    std::size_t n_degenerate = 0;
    for (std::size_t f = 0; f < nt; ++f) {
        const Tri& t = T[f];
        const char* reason = nullptr;
        double area = 0.0;
        if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
            reason = "repeated vertex index";
        } else {
            area = 0.5 * std::sqrt(CGAL::cross_product(P[t[1]] - P[t[0]], P[t[2]] - P[t[0]]).squared_length());
            if (CGAL::collinear(P[t[0]], P[t[1]], P[t[2]]))
                reason = "collinear or coincident corners (zero area)";
            else if (area <= min_area)
                reason = "area below the threshold";
        }
        if (!reason) continue;
        bad[f] = 1;
        if (n_degenerate++ < listed) {
            bp::dict d;
            d["face"] = f; d["reason"] = reason; d["vertices"] = tri_tuple(t); d["area"] = area;
            d["coords"] = coords(P, {t[0], t[1], t[2]});
            degenerate.append(d);
        }
    }
    rep["degenerate_faces"] = n_degenerate;
    rep["degenerate"] = degenerate;

    // ---- 2. duplicate faces: same vertex set as an earlier face, either orientation
    std::map<Tri, std::size_t> seen;
    bp::list duplicates;
    std::size_t n_duplicate = 0;
    for (std::size_t f = 0; f < nt; ++f) {
        if (bad[f]) continue;
        Tri key = T[f];
        std::sort(key.begin(), key.end());
        auto ins = seen.emplace(key, f);
        if (ins.second) continue;
        bad[f] = 2;
        const std::size_t g = ins.first->second;
        if (n_duplicate++ < listed) {
            // same orientation iff f is a cyclic rotation of g
            bool same = false;
            for (int r = 0; r < 3; ++r)
                same = same || (T[f][0] == T[g][r] && T[f][1] == T[g][(r + 1) % 3] && T[f][2] == T[g][(r + 2) % 3]);
            bp::dict d;
            d["face"] = f; d["duplicate_of"] = g; d["same_orientation"] = same; d["vertices"] = tri_tuple(T[f]);
            d["coords"] = coords(P, {T[f][0], T[f][1], T[f][2]});
            duplicates.append(d);
        }
    }
    rep["duplicate_faces"] = n_duplicate;
    rep["duplicates"] = duplicates;

    // the faces the topology checks see: neither degenerate nor a duplicate (the first copy stays)
    std::vector<std::size_t> keep;
    for (std::size_t f = 0; f < nt; ++f)
        if (!bad[f]) keep.push_back(f);

    {  // CGAL's verdict on the soup as given (valid, consistently oriented, manifold polygon mesh)
        std::vector<std::vector<std::size_t>> polys(nt);
        for (std::size_t f = 0; f < nt; ++f) polys[f] = {T[f][0], T[f][1], T[f][2]};
        rep["is_polygon_mesh"] = PMP::is_polygon_soup_a_polygon_mesh(polys);
    }

    // ---- 3. edges of the kept faces: border (1 face), manifold (2), non-manifold (> 2)
    std::map<Edge, std::vector<std::pair<std::size_t, bool>>> edges;  // face (input id), traversed min->max
    for (std::size_t f : keep)
        for (int k = 0; k < 3; ++k) {
            const std::size_t a = T[f][k], b = T[f][(k + 1) % 3];
            edges[{std::min(a, b), std::max(a, b)}].push_back({f, a < b});
        }
    std::size_t n_border = 0, n_nonmanifold = 0, n_inconsistent = 0;
    bp::list nonmanifold, inconsistent;
    UnionFind uf(nt);
    for (const auto& e : edges) {
        const auto& fs = e.second;
        if (fs.size() == 1) {
            ++n_border;
        } else if (fs.size() > 2) {
            if (n_nonmanifold++ < listed) {
                bp::dict d;
                bp::list faces;
                for (const auto& x : fs) faces.append(x.first);
                d["edge"] = bp::make_tuple(e.first.first, e.first.second);
                d["coords"] = coords(P, {e.first.first, e.first.second});
                d["faces"] = faces;
                nonmanifold.append(d);
            }
        } else {
            uf.unite(fs[0].first, fs[1].first);
            if (fs[0].second == fs[1].second && n_inconsistent++ < listed) {
                // the direction both faces run along the edge
                const std::size_t a = fs[0].second ? e.first.first : e.first.second;
                const std::size_t b = fs[0].second ? e.first.second : e.first.first;
                bp::dict d;
                d["edge"] = bp::make_tuple(a, b);
                d["coords"] = coords(P, {a, b});
                d["faces"] = bp::make_tuple(fs[0].first, fs[1].first);
                inconsistent.append(d);
            } else if (fs[0].second == fs[1].second) {
                ++n_inconsistent;
            }
        }
    }
    rep["border_edges"] = n_border;
    rep["non_manifold_edges"] = n_nonmanifold;
    rep["non_manifold"] = nonmanifold;
    rep["inconsistent_edges"] = n_inconsistent;
    rep["inconsistent"] = inconsistent;

    // ---- 4. orientation with CGAL's orient_polygon_soup on a copy of the kept faces
    std::vector<Point> opts(P);
    std::vector<std::vector<std::size_t>> opolys;
    opolys.reserve(keep.size());
    for (std::size_t f : keep) opolys.push_back({T[f][0], T[f][1], T[f][2]});
    std::vector<std::size_t> reversed;
    std::vector<std::pair<std::size_t, std::size_t>> nm_vertices, duplicated;
    OrientVisitor vis(&reversed, &nm_vertices, &duplicated);
    PMP::orient_polygon_soup(opts, opolys, CGAL::parameters::visitor(vis));
    std::vector<std::size_t> original(opts.size());  // copy made by orient_polygon_soup -> input vertex
    std::iota(original.begin(), original.end(), std::size_t(0));
    for (const auto& d : duplicated) original[d.second] = d.first;
    for (std::size_t v = nv; v < opts.size(); ++v)
        while (original[v] >= nv) original[v] = original[original[v]];

    // per connected component (through manifold edges), the faces whose orientation disagrees with
    // the majority of the component are the flipped ones (ties: the component's lowest face wins)
    std::vector<char> was_reversed(keep.size(), 0);
    for (std::size_t p : reversed) was_reversed[p] ^= 1;
    std::map<std::size_t, std::array<std::size_t, 3>> comp;  // root -> (faces, reversed, lowest face reversed)
    for (std::size_t i = 0; i < keep.size(); ++i) {
        const std::array<std::size_t, 3> first{0, 0, was_reversed[i] ? std::size_t(1) : std::size_t(0)};
        auto& c = comp.emplace(uf.find(keep[i]), first).first->second;
        ++c[0];
        c[1] += was_reversed[i];
    }
    std::vector<char> flip_back(keep.size(), 0);  // components where CGAL turned the majority around
    std::size_t n_flipped = 0;
    bp::list flipped;
    for (std::size_t i = 0; i < keep.size(); ++i) {
        const auto& c = comp[uf.find(keep[i])];
        const bool majority_reversed = 2 * c[1] > c[0] || (2 * c[1] == c[0] && c[2]);
        flip_back[i] = majority_reversed;
        if (bool(was_reversed[i]) != majority_reversed && n_flipped++ < listed) {
            const Tri& t = T[keep[i]];
            bp::dict d;
            d["face"] = keep[i]; d["vertices"] = tri_tuple(t); d["coords"] = coords(P, {t[0], t[1], t[2]});
            flipped.append(d);
        }
    }
    rep["flipped_faces"] = n_flipped;
    rep["flipped"] = flipped;
    rep["orientation_components"] = comp.size();

    std::sort(nm_vertices.begin(), nm_vertices.end());
    nm_vertices.erase(std::unique(nm_vertices.begin(), nm_vertices.end(),
                                  [](const auto& a, const auto& b) { return a.first == b.first; }),
                      nm_vertices.end());
    bp::list nmv;
    for (std::size_t i = 0; i < nm_vertices.size() && i < listed; ++i) {
        bp::dict d;
        d["vertex"] = nm_vertices[i].first; d["fans"] = nm_vertices[i].second;
        d["coords"] = coords(P, {nm_vertices[i].first})[0];
        nmv.append(d);
    }
    rep["non_manifold_vertices"] = nm_vertices.size();
    rep["non_manifold_vertex_list"] = nmv;

    // ---- 5. a Surface_mesh of the kept faces, in the input's (majority) orientation
    bp::object none;
    rep["boundary_loops"] = none; rep["loops"] = bp::list(); rep["closed"] = none;
    rep["components"] = none; rep["volumes"] = bp::list(); rep["orientation"] = none;
    rep["self_intersections"] = none; rep["self_intersecting"] = bp::list();
    for (std::size_t i = 0; i < keep.size(); ++i)
        if (flip_back[i]) std::reverse(opolys[i].begin(), opolys[i].end());
    // with non-manifold edges orient_polygon_soup splits the surface there: its borders and
    // intersections would be artefacts of the split, so they are not reported
    if (n_nonmanifold > 0 || keep.empty() || !PMP::is_polygon_soup_a_polygon_mesh(opolys)) return rep;
    Mesh mesh;
    PMP::polygon_soup_to_polygon_mesh(opts, opolys, mesh);
    if (mesh.number_of_faces() != keep.size())
        throw std::runtime_error("_meshcheck: face count changed building the mesh");
    auto face_id = [&](Mesh::Face_index fi) { return keep[static_cast<std::size_t>(fi.idx())]; };
    auto vert_id = [&](Mesh::Vertex_index vi) { return original[static_cast<std::size_t>(vi.idx())]; };

    // boundary loops (holes or intended rims), longest first
    std::vector<Mesh::Halfedge_index> cycles;
    PMP::extract_boundary_cycles(mesh, std::back_inserter(cycles));
    struct Loop { std::size_t edges; double length; std::vector<std::size_t> verts, faces; };
    std::vector<Loop> loops;
    for (auto h0 : cycles) {
        Loop L{0, 0.0, {}, {}};
        auto h = h0;
        do {
            ++L.edges;
            L.length += std::sqrt(CGAL::squared_distance(mesh.point(mesh.source(h)), mesh.point(mesh.target(h))));
            if (L.verts.size() < listed) L.verts.push_back(vert_id(mesh.source(h)));
            if (L.faces.size() < listed) {
                const std::size_t f = face_id(mesh.face(mesh.opposite(h)));
                if (std::find(L.faces.begin(), L.faces.end(), f) == L.faces.end()) L.faces.push_back(f);
            }
            h = mesh.next(h);
        } while (h != h0);
        loops.push_back(std::move(L));
    }
    std::stable_sort(loops.begin(), loops.end(), [](const Loop& a, const Loop& b) { return a.length > b.length; });
    bp::list loop_list;
    for (std::size_t i = 0; i < loops.size() && i < listed; ++i) {
        bp::dict d;
        bp::list vs, fs;
        for (auto v : loops[i].verts) vs.append(v);
        for (auto f : loops[i].faces) fs.append(f);
        d["edges"] = loops[i].edges; d["length"] = loops[i].length; d["vertices"] = vs; d["faces"] = fs;
        d["coords"] = coords(P, loops[i].verts);
        loop_list.append(d);
    }
    rep["boundary_loops"] = loops.size();
    rep["loops"] = loop_list;
    const bool closed = loops.empty() && CGAL::is_closed(mesh);
    rep["closed"] = closed;

    auto fcc = mesh.add_property_map<Mesh::Face_index, std::size_t>("f:cc", 0).first;
    const std::size_t ncc = PMP::connected_components(mesh, fcc);
    rep["components"] = ncc;

    // ---- 6. self-intersections (CGAL's box-intersection filter, pairs re-tested on input ids)
    std::size_t n_si = 0;
    if (self_intersections) {
        std::vector<std::pair<Mesh::Face_index, Mesh::Face_index>> pairs;
        PMP::self_intersections(mesh, std::back_inserter(pairs));
        std::vector<std::pair<std::size_t, std::size_t>> real;
        for (const auto& pr : pairs) {
            std::size_t a = face_id(pr.first), b = face_id(pr.second);
            if (faces_really_intersect(P, T[a], T[b])) real.push_back({std::min(a, b), std::max(a, b)});
        }
        std::sort(real.begin(), real.end());
        bp::list si;
        for (std::size_t i = 0; i < real.size() && i < listed; ++i) {
            const Tri& ta_ = T[real[i].first];
            const Tri& tb_ = T[real[i].second];
            bp::dict d;
            d["faces"] = bp::make_tuple(real[i].first, real[i].second);
            d["coords"] = bp::make_tuple(coords(P, {ta_[0], ta_[1], ta_[2]}), coords(P, {tb_[0], tb_[1], tb_[2]}));
            si.append(d);
        }
        n_si = real.size();
        rep["self_intersections"] = n_si;
        rep["self_intersecting"] = si;
    }

    // ---- 7. closed and consistently oriented: which way do the normals point?
    // Each closed surface component bounds a volume; it is "outward" when its normals point away from
    // the volume it bounds (for a component nested inside another one, i.e. a cavity wall, that is
    // towards the cavity's inside: CGAL's nesting levels decide).
    if (closed && n_inconsistent == 0 && n_si == 0) {
        std::vector<double> vol(ncc, 0.0);
        std::vector<std::size_t> nfaces(ncc, 0), lowest(ncc, nt);
        for (auto fi : mesh.faces()) {
            auto h = mesh.halfedge(fi);
            const Point& a = mesh.point(mesh.source(h));
            const Point& b = mesh.point(mesh.target(h));
            const Point& c = mesh.point(mesh.target(mesh.next(h)));
            const std::size_t cc = fcc[fi];
            vol[cc] += CGAL::to_double(CGAL::determinant(a - CGAL::ORIGIN, b - CGAL::ORIGIN, c - CGAL::ORIGIN)) / 6.0;
            ++nfaces[cc];
            lowest[cc] = std::min(lowest[cc], face_id(fi));
        }
        std::vector<bool> cc_outward(ncc, PMP::is_outward_oriented(mesh));
        std::vector<std::size_t> nesting(ncc, 0);
        if (ncc > 1) {
            auto fvol = mesh.add_property_map<Mesh::Face_index, std::size_t>("f:vol", 0).first;
            PMP::volume_connected_components(mesh, fvol,
                                             CGAL::parameters::face_connected_component_map(fcc)
                                                 .is_cc_outward_oriented(std::ref(cc_outward))
                                                 .nesting_levels(std::ref(nesting)));
        }
        bp::list vl;
        std::size_t n_out = 0;
        for (std::size_t c = 0; c < ncc; ++c) {
            const bool out = cc_outward[c] == (nesting[c] % 2 == 0);
            n_out += out;
            bp::dict d;
            d["faces"] = nfaces[c]; d["lowest_face"] = lowest[c]; d["signed_volume"] = vol[c];
            d["nesting_level"] = nesting[c]; d["outward"] = out;
            vl.append(d);
        }
        rep["volumes"] = vl;
        rep["orientation"] = n_out == ncc ? "outward" : (n_out == 0 ? "inward" : "mixed");
    }
    return rep;
}

}  // namespace

BOOST_PYTHON_MODULE(_meshcheck) {
    Py_Initialize();
    np::initialize();
    bp::register_exception_translator<std::invalid_argument>(&translate_invalid);
    bp::def("check", &check,
            (bp::arg("vertices"), bp::arg("triangles"), bp::arg("area_tolerance") = 1e-12,
             bp::arg("self_intersections") = true, bp::arg("max_listed") = 5),
            "Check a triangle soup; returns a report dict (see docs/meshes.md).");
}
