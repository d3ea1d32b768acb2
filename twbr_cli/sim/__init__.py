"""Integration: settings and the trajectory record (:mod:`.settings`), the open loop with
``solve_ivp`` (:mod:`.open_loop`), the digital closed loop (:mod:`.closed_loop`), the metrics of
a run (:mod:`.metrics`), and batches of thousands of cases (:mod:`.batch`, numba kernels in
:mod:`.batch_kernels`, the closed loop vectorised across cases in :mod:`.sweep_kernels` with the
polynomial sine/cosine of :mod:`.vec_math`)."""
