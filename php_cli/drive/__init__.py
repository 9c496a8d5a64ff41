"""Driving: the double-edge interpreter (Path, DLF), the MPC controller and the agents.

- :mod:`php_cli.drive.interpreter`: a double-edge (label or prediction) into a
  :class:`~php_cli.drive.interpreter.Trajectory` [Path, Speed, Stop] (paper Eq. 9-11);
- :mod:`php_cli.drive.mpc`: a linear time-varying MPC over the kinematic bicycle model
  that tracks a trajectory (OSQP);
- :mod:`php_cli.drive.agents`: the ``php``, ``privileged`` and ``autopilot`` agents behind
  one interface (:func:`~php_cli.drive.agents.make_agent`);
- :mod:`php_cli.drive.live`: the four camera views rendered live, as ``php gen-data`` does.
"""
