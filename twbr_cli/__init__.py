"""twbr: reproduce, check and extend Ghaffari, Shariati & Shamekhi's modified dynamics
of two-wheeled self-balancing robots (models, derivation, control, sweeps, reports)."""

__version__ = "0.1.0"
