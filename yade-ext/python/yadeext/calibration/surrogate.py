"""The Gaussian-process surrogate of one simulation group (scikit-learn).

One GP per group (test x quantity x string conditions) on the group's effective inputs scaled to
[0, 1] (log-scaled inputs on their log), numeric modelled conditions as further inputs, with a learned
white-noise term: the run-to-run scatter of a DEM angle.
"""
import math

import numpy as np

__all__ = ["Surrogate"]


class Surrogate:
    """One Gaussian process per group on the group's effective inputs (scaled to [0, 1])."""

    def __init__(self, input_names, ranges, numeric_conditions, cond_ranges, seed):
        self.input_names = list(input_names)
        self.ranges = ranges
        self.numeric_conditions = list(numeric_conditions)
        self.cond_ranges = cond_ranges
        self.seed = seed
        self.gp = None
        self.noise_std = None
        self.n_train = 0

    def x(self, inputs, conditions):
        row = []
        for n in self.input_names:
            lo, hi, scale = self.ranges[n]
            v = inputs[n]
            row.append((math.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo)) if scale == "log"
                       else (v - lo) / (hi - lo))
        for c in self.numeric_conditions:
            lo, hi = self.cond_ranges[c]
            row.append(0.5 if hi <= lo else (float(conditions[c]) - lo) / (hi - lo))
        return row

    def x_array(self, inputs, conditions):
        """x() for many input sets at once: inputs maps each input name to an array; returns (B, d)."""
        cols = []
        for n in self.input_names:
            lo, hi, scale = self.ranges[n]
            v = np.asarray(inputs[n], float)
            cols.append((np.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo)) if scale == "log"
                        else (v - lo) / (hi - lo))
        B = len(cols[0]) if cols else 1
        for c in self.numeric_conditions:
            lo, hi = self.cond_ranges[c]
            cols.append(np.full(B, 0.5 if hi <= lo else (float(conditions[c]) - lo) / (hi - lo)))
        return np.column_stack(cols)

    def fit(self, X, y):
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel
        X, y = np.asarray(X, float), np.asarray(y, float)
        d = X.shape[1]
        kernel = (ConstantKernel(1.0, (1e-3, 1e3)) * Matern(length_scale=np.full(d, 0.5),
                                                             length_scale_bounds=(0.05, 20.0), nu=2.5)
                  + WhiteKernel(1e-2, (1e-6, 1.0)))
        gp = GaussianProcessRegressor(kernel=kernel, normalize_y=True, n_restarts_optimizer=3,
                                      random_state=self.seed)
        import warnings
        with warnings.catch_warnings():
            # hyper-parameters at a bound are expected with few runs; the fit is still usable
            warnings.simplefilter("ignore")
            gp.fit(X, y)
        self.gp = gp
        self.n_train = len(y)
        white = gp.kernel_.k2.noise_level
        self.noise_std = float(math.sqrt(white) * gp._y_train_std) if hasattr(gp, "_y_train_std") else float(
            math.sqrt(white) * np.std(y))
        return self

    def predict(self, X):
        """Mean and std of the *latent* (noise-free) response."""
        X = np.atleast_2d(np.asarray(X, float))
        mu, sd = self.gp.predict(X, return_std=True)
        # return_std includes the white noise: take it out (latent uncertainty)
        var = np.maximum(sd ** 2 - self.noise_std ** 2, 0.0)
        return mu, np.sqrt(var)

    def describe(self):
        return {"inputs": self.input_names + self.numeric_conditions, "kernel": str(self.gp.kernel_),
                "noise_std": self.noise_std, "n_train": self.n_train,
                "log_marginal_likelihood": float(self.gp.log_marginal_likelihood_value_)}
