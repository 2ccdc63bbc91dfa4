"""Shared helpers of the FCMAC tests."""

from cranectl.fcmac import FCMACParams


def random_params(config, rng, w_scale=1.0, sigma_lo=0.2):
    """Random parameters with nonzero weights (the seeded init has W = 0)."""
    P, L, n = config.n_outputs, config.n_rules, config.n_inputs
    return FCMACParams(
        W=rng.normal(0.0, w_scale, (P, L)),
        c=rng.uniform(0.0, 1.0, (L, n)),
        sigma=rng.uniform(sigma_lo, 1.0, (L, n)),
    )
