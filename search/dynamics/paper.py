"""Published figures of Dumitriu et al. (2018), Table 1, and the choices that reproduce it.

Works are in J (the paper writes Nm), torques in Nm.
"""
from __future__ import annotations

#: Columns of Table 1, in order.
TABLE1_COLUMNS = ("W1", "W2", "W3", "W", "max_G1", "max_G2", "max_G3")

#: The paper's Table 1, row by row. The printed W(sum) of cos_var, 7.41e-4, is a misprint:
#: its three parts sum to 7.41e-5, which is what is kept here (see TABLE1_NOTES).
TABLE1 = {
    "a+a-": (9.74e-5, 1.27e-5, 1.34e-6, 1.11e-4, 5.67e-5, 4.56e-5, 4.74e-6),
    "cos_var": (6.22e-5, 1.07e-5, 1.13e-6, 7.41e-5, 5.98e-5, 2.32e-5, 2.32e-6),
    "linear": (3.47e-5, 8.14e-6, 8.50e-7, 4.37e-5, 3.94e-4, 1.30e-4, 1.23e-5),
    "bilinear": (3.49e-5, 9.10e-6, 8.77e-7, 4.49e-5, 3.70e-4, 1.14e-4, 1.34e-5),
}

TABLE1_NOTES = {
    ("cos_var", "W"): ("W(sum) of cos_var is printed as 7.41e-4 in the paper, a misprint: its "
                       "W1 + W2 + W3 = 7.41e-5"),
}

#: The best bilinear midpoint of the paper's ~20 manual draws (Fig. 13), in degrees.
BEST_BILINEAR_MIDPOINT_DEG = (5.19, 94.35, -19.36)

#: Blend duration in s for the linear and bilinear techniques. The paper does not state it; 0.64 s
#: puts every cell of our linear row within 1% of the paper's (see README).
BLEND_DURATION = 0.64
