"""The fast backend of the closed loop: one compiled kernel runs the whole run (plant, control
grid, measurement noise and filter, controller) over flat records, compiled once for every
controller and plant (:mod:`.loop`). :mod:`.plant_terms` evaluates the plant (M, h, J_Φ, J̇v,
the contact) from ftpf's own chain kernels (:mod:`ftpf.model.chain`); :mod:`.controller_terms`
fills the ADP law's and the baseline's inputs and calls the same laws as the Python reference
(:mod:`ftpf.control.adp`, :mod:`ftpf.control.baseline`); :mod:`.backend` packs a built
scenario into the records and the log back into a :class:`~ftpf.results.Result`.
"""
