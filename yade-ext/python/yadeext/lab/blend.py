"""Blends: a particle material made of several component materials by mass (a card of kind "blend").

The one home of what every blend user shares (the repose tests' fill, the equipment studies' feed):

* component_psd(card, material) -- a component's size distribution as the card gives it (a blend
  card's component entry, or a plain card's own psd);
* distribution(psd, size_scale, name) -- that psd as a lab.psd.SizeDistribution, sizes scaled;
* components(card, size_scale) -- a blend card's components: their own cards (loaded from the blend
  card's folder, as load_material checks them), mass fractions and size distributions;
* sample_fill(components, total_mass_kg, rng, ...) -- a fill of spheres sampled by mass per
  component (each component's share of the mass from its own distribution, lab.psd.sample_diameters),
  each sphere tagged with its component; its report() gives the realised mass fraction and sphere
  count per component (result.json's ``blend``);
* material_pairs(names, wall) -- every pair a scene of those particle materials and that wall needs.

The realised mass fractions differ from the targets by the rounding of the per-class sphere counts
(lab.psd: at most half a mean particle per size class and component) and the stratified draws inside
a class: for a fill of many particles that is below one particle's share of the fill's mass
(tests/python/test_blend.py checks it; docs/validation.md).
"""
import itertools
from dataclasses import dataclass

import numpy as np

from yadeext.lab import materials as mat_mod
from yadeext.lab import psd as psd_mod

__all__ = ["Component", "FillSample", "component_psd", "distribution", "components", "sample_fill",
           "fill_mass_kg", "material_pairs", "pair_name", "mass_median_diameter_m"]


@dataclass(frozen=True)
class Component:
    """One material of a blend: its own card, its share of the mass and its size distribution."""
    card: object
    mass_fraction: float
    distribution: object

    @property
    def name(self):
        return self.card.name


def component_psd(card, material):
    """The size distribution (the card's psd dict) of ``material`` as ``card`` gives it: a blend
    card's entry for that component, or a plain material card's own psd; None if it gives none."""
    if card.kind == "blend":
        return card.component_psds.get(material)
    return card.psd


def distribution(psd, size_scale=1.0, name=""):
    """A card's psd dict as a SizeDistribution, every size times size_scale."""
    return psd_mod.SizeDistribution([size_scale * d for d in psd["sizes_m"]], psd["passing_fraction"], name=name,
                                    size_meaning=psd.get("size_meaning") or "sphere diameter = sieve size")


def components(card, size_scale=1.0):
    """[Component] of a blend card, in the card's order (each component card loaded from the blend
    card's folder, where load_material found it). MaterialNotSimulatableError if a component lacks
    density, E or nu (require_simulatable)."""
    if card.kind != "blend":
        raise ValueError("%s: '%s' is not a blend (kind %r)" % (card.path, card.name, card.kind))
    card.require_simulatable()
    out = []
    for m, w in card.components:
        comp = mat_mod.load_material(card.path.parent / ("%s.toml" % m))
        out.append(Component(comp, float(w), distribution(card.component_psds[m], size_scale,
                                                          name="%s (%s)" % (m, card.name))))
    return out


def fill_mass_kg(components_, volume_m3, solid_fraction):
    """Mass of a fill of ``volume_m3`` at ``solid_fraction`` made of the components by mass: the solid
    volume is sum_k w_k M / rho_k, so M = V phi / sum_k (w_k / rho_k)."""
    return volume_m3 * solid_fraction / sum(c.mass_fraction / c.card.density_kg_m3 for c in components_)


@dataclass
class FillSample:
    """Spheres of a blend fill: diameters_m (N,), component (N,) index into ``components``, the
    per-component lab.psd.SampleResult and the requested total mass."""
    components: list
    diameters_m: np.ndarray
    component: np.ndarray
    samples: list
    requested_total_mass_kg: float
    policy: str

    @property
    def materials(self):
        """The material name of each sphere."""
        names = [c.name for c in self.components]
        return [names[k] for k in self.component]

    @property
    def densities_kg_m3(self):
        rho = np.array([c.card.density_kg_m3 for c in self.components])
        return rho[self.component]

    @property
    def masses_kg(self):
        d = self.diameters_m
        return self.densities_kg_m3 * (np.pi / 6.0) * (d * d * d)

    def report(self):
        """JSON-ready: per component the target and realised mass fraction, sphere count, mass and the
        size sample's own report (lab.psd.SampleResult.report); the largest sphere's share of the mass
        (the resolution of the realised fractions)."""
        m = self.masses_kg
        total = float(m.sum())
        comps = []
        for k, (c, s) in enumerate(zip(self.components, self.samples)):
            mk = float(m[self.component == k].sum())
            comps.append({"material": c.name, "target_mass_fraction": c.mass_fraction,
                          "realised_mass_fraction": mk / total, "count": int(np.sum(self.component == k)),
                          "mass_kg": mk, "density_kg_m3": c.card.density_kg_m3, "psd_sample": s.report()})
        return {"components": comps, "count": int(self.diameters_m.size), "total_mass_kg": total,
                "requested_total_mass_kg": self.requested_total_mass_kg, "policy": self.policy,
                "largest_particle_mass_share": float(m.max()) / total,
                "max_fraction_error": max(abs(c["realised_mass_fraction"] - c["target_mass_fraction"])
                                          for c in comps)}


def sample_fill(components_, total_mass_kg, rng, fines="cutoff", fines_diameter_m=None, min_diameter_m=None):
    """A FillSample of ``total_mass_kg``: component k gets w_k x total_mass_kg, drawn by mass from its own
    distribution (lab.psd.sample_diameters, the fines policy applied per component); the spheres of
    all components are then shuffled together (one rng)."""
    samples = [psd_mod.sample_diameters(c.distribution, total_mass_kg=c.mass_fraction * total_mass_kg,
                                        density_kg_m3=c.card.density_kg_m3, rng=rng, fines=fines,
                                        fines_diameter_m=fines_diameter_m, min_diameter_m=min_diameter_m)
               for c in components_]
    d = np.concatenate([np.asarray(s.diameters_m, float) for s in samples])
    k = np.concatenate([np.full(s.count, i, dtype=np.int64) for i, s in enumerate(samples)])
    order = rng.permutation(d.size)
    return FillSample(list(components_), d[order], k[order], samples, float(total_mass_kg), samples[0].policy)


def mass_median_diameter_m(diameters_m, masses_kg):
    """The diameter below which half the mass lies (the fill's d50 by mass)."""
    order = np.argsort(diameters_m, kind="stable")
    cum = np.cumsum(np.asarray(masses_kg, float)[order])
    return float(np.asarray(diameters_m, float)[order][np.searchsorted(cum, 0.5 * cum[-1])])


def pair_name(a, b):
    """A pair's name as the pair cards and study files spell it: the two names sorted, joined by '__'."""
    return "__".join(sorted((a, b)))


def material_pairs(names, wall=None):
    """[(a, b, role)] of every pair a scene of particle materials ``names`` (and a ``wall``) needs: each
    particle pair once (role "particle_particle"), then each particle with the wall ("particle_wall")."""
    out = [(a, b, "particle_particle") for a, b in itertools.combinations_with_replacement(names, 2)]
    if wall is not None:
        out += [(n, wall, "particle_wall") for n in names]
    return out
