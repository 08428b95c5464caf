"""Hand-written parameter sets shared by the proofs tests."""


def section4():
    """Section-4-like values (paper-given ones kept, open ones chosen)."""
    return {"n_followers": 3, "n_obstacles": 2, "d_min": -0.1, "d_max": 0.6,
            "v_L_max": 0.5, "omega_L_max": 0.5, "v_max": 2.0, "omega_max": 30.0,
            "K_f": 5.0, "rho_f": 0.01, "rho_1": 2.0, "rho_rdv": 0.1, "K_rdv": 1.0,
            "kappa": 0.5, "rho_2": 0.1, "k": 0.9, "delta": [0.8, 0.9, 1.0],
            "Lambda": [1.5, 1.5, 1.5], "lambda": [0.5, 0.5, 0.5],
            "delta_tilde": [1.2, 1.2, 1.2], "eta_bar": 0.05}


def admissible():
    """A set satisfying every condition (worked out by hand in test_conditions)."""
    return {"n_followers": 1, "n_obstacles": 0, "d_min": 0.0, "d_max": 0.05,
            "v_L_max": 0.5, "omega_L_max": 0.5, "v_max": 3.0, "omega_max": 5.0,
            "K_f": 1.0, "rho_f": 0.1, "rho_1": 0.5, "rho_rdv": 2.0, "K_rdv": 1.0,
            "kappa": 0.5, "rho_2": 10.0, "k": 0.4, "eta_bar": 0.05, "delta": [0.8],
            "Lambda": [1.0], "lambda": [0.6], "delta_tilde": [1.0]}


CORRECTED = {"denominator": "corrected", "rendezvous_omega": "corrected"}
LITERAL = {"denominator": "literal", "rendezvous_omega": "eq14"}
