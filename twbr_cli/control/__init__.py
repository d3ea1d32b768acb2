"""Control laws, as functions of the sampled state and the controller's own model: today the
paper's sliding-mode controller (:mod:`.sliding_mode`, Sect. 3). The loop that runs a law on a
plant is :mod:`twbr_cli.sim.closed_loop`."""
