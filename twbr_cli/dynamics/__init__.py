"""The robot's physics, numpy only: the state layout, the parameters (Table 5), the two
models' equations of motion (MM and CM, one canonical form ``M(q) vdot = f``), their energy,
and the ground's contact forces. Nothing here does I/O or imports another twbr layer."""
