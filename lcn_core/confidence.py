"""The 95 % quantiles every interval in lcn-lab is drawn with, as numbers: the modules that draw
them are imported by the dashboard, and SciPy, which computes them, takes seconds to import."""

LIKELIHOOD_RATIO_95 = 3.841458820694124  # scipy.stats.chi2.ppf(0.95, 1): a profile likelihood's cut
Z_95 = 1.959963984540054  # scipy.stats.norm.ppf(0.975): a normal interval's half-width in sds
