"""The batched closed-loop twin: many controller/plant loops at once, compiled.

The analytic plant (fixed-step RK4, the voltage held over each control period, as
:class:`~flexjoint_mj.plant.AnalyticPlant`) in closed loop with T1, IT2 or PD
control, B independent runs per call, parallel over runs with numba.
"""
