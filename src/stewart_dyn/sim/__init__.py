r"""Simulation: the two plants (Eq. 26 force-source cylinders, the valve-driven servo-hydraulic
experiment plant) and their drawn parameters, sensors, the loop delay, integrators and the
multi-rate step, the compiled and SIMD rollouts, batching, the closed loop
(:class:`~stewart_dyn.sim.simulate.ClosedLoop`) and the array metrics of a rollout.

May import: :mod:`stewart_dyn.core`, :mod:`stewart_dyn.hydraulics`, :mod:`stewart_dyn.model`.
"""
