"""Diagnostic of a turning shaft's torque (issue 16 item 4; not used by any study): the resisting torque of a
screen shaft split by where and how the spheres load it, the same arithmetic on both engines' contact lists.

Per contact on a shaft's mesh: the contact point p, the force F on the wall, the sphere's centre x and radius r
and the overlap. The resisting torque about +y through the shaft's centre c is -((p - c) x F)_y; it is split
into the part of the force along the contact normal and the rest (friction), and binned by

* the facet class: "hub" (p within 1 cm of the hub radius), "rim" (within 1 cm of the disc radius, p inside a
  disc's thickness), "face" (the rest: a disc's flat face);
* the contact point's angle about the axis, theta = atan2(z, x) in 12 bins of 30 degrees;
* "inside": the sphere's centre inside the shaft's solid (a disc or the hub; inscribed radii);
* the overlap as a fraction of r (bins 0-5, 5-10, 10-20, 20 % and above).

Standard library and numpy only (the YADE worker imports it)."""
import math

import numpy as np

CLASSES = ("hub", "rim", "face")
N_THETA = 12
OVERLAP_EDGES = (0.05, 0.10, 0.20)


class ShaftBins:
    """Running sums of one shaft's resisting torque split as the module says (every reading adds once)."""

    def __init__(self, center, disc_radius, hub_radius, disc_y, thickness):
        self.c = np.asarray(center, float)
        self.R, self.rh = float(disc_radius), float(hub_radius)
        self.disc_y = np.asarray(disc_y, float)
        self.t = float(thickness)
        self.n = 0
        self.cls = np.zeros((len(CLASSES), N_THETA, 2))      # [class, theta bin, normal/tangential]
        self.inside = np.zeros(2)                            # torque from contacts of spheres centred inside
        self.n_inside = 0                                    # readings x contacts with the centre inside
        self.ovl = np.zeros(len(OVERLAP_EDGES) + 1)
        self.total = []                                      # per reading: the shaft's resisting torque
        self.contacts = np.zeros(len(CLASSES))               # contact counts per class (summed over readings)
        self.fn = np.zeros(len(CLASSES))                     # normal force sums per class

    def add(self, p, f, normal, x, r, overlap):
        """One reading: arrays p, f (force on the wall), normal (unit, any sign), x, r, overlap of the shaft's
        contacts. Returns the reading's resisting torque."""
        self.n += 1
        if not len(p):
            self.total.append(0.0)
            return 0.0
        p, f, nrm, x = (np.asarray(a, float).reshape(-1, 3) for a in (p, f, normal, x))
        r, overlap = np.asarray(r, float), np.asarray(overlap, float)
        d = p - self.c
        fn_vec = (f * nrm).sum(axis=1)[:, None] * nrm
        ft_vec = f - fn_vec

        def res(F):
            return -(d[:, 2] * F[:, 0] - d[:, 0] * F[:, 2])
        tn, tt = res(fn_vec), res(ft_vec)
        rho = np.hypot(d[:, 0], d[:, 2])
        dy = np.min(np.abs((p[:, 1][:, None]) - self.disc_y[None, :]), axis=1)
        k = np.where(np.abs(rho - self.rh) < 0.01, 0,
                     np.where((np.abs(rho - self.R) < 0.01) & (dy <= 0.5 * self.t + 1e-3), 1, 2))
        th = np.floor((np.arctan2(d[:, 2], d[:, 0]) + math.pi) / (2 * math.pi) * N_THETA).astype(int) % N_THETA
        np.add.at(self.cls, (k, th, 0), tn)
        np.add.at(self.cls, (k, th, 1), tt)
        np.add.at(self.contacts, k, 1)
        np.add.at(self.fn, k, np.sqrt((fn_vec * fn_vec).sum(axis=1)))
        xc = x - self.c
        xrho = np.hypot(xc[:, 0], xc[:, 2])
        xdy = np.min(np.abs(x[:, 1][:, None] - self.disc_y[None, :]), axis=1)
        ins = (xrho < self.rh * math.cos(math.pi / 24)) | ((xrho < self.R * math.cos(math.pi / 24))
                                                           & (xdy < 0.5 * self.t))
        self.inside += [tn[ins].sum(), tt[ins].sum()]
        self.n_inside += int(ins.sum())
        ob = np.searchsorted(OVERLAP_EDGES, overlap / r)
        np.add.at(self.ovl, ob, tn + tt)
        tot = float(tn.sum() + tt.sum())
        self.total.append(tot)
        return tot

    def result(self):
        """Means per reading (N m): by class x theta x (normal, tangential), inside, by overlap bin; the
        per-reading totals; contact counts and mean normal force per class per reading."""
        n = max(self.n, 1)
        return {"readings": self.n, "by_class_theta_nt": (self.cls / n).tolist(), "classes": list(CLASSES),
                "inside_nt": (self.inside / n).tolist(), "inside_contacts_per_reading": self.n_inside / n,
                "by_overlap": (self.ovl / n).tolist(), "overlap_edges": list(OVERLAP_EDGES),
                "contacts_per_reading": (self.contacts / n).tolist(), "normal_force_per_reading": (self.fn / n).tolist(),
                "total": self.total}
