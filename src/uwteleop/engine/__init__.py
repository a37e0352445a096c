"""The engines that compose the blocks (:mod:`uwteleop.blocks`) into the sampled-data loop:

- :mod:`.step` — one control period, in the order of the block diagram (sense, master controller,
  slave controller, hold, integrate the plant by RK4): the one step every loop runs;
- :mod:`.single` — one run (:func:`uwteleop.simulate`);
- :mod:`.batch` — B runs, time-major, on all cores;
- :mod:`.signals` — the time-only signals, computed once per run on the integrator's grid;
- :mod:`.log` — the logged signals' columns;
- :mod:`.settings` — ``[sim]``.

The deployed site controllers (:mod:`uwteleop.deploy`) run the same compiled controller blocks.
"""
