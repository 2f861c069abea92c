"""The elastic-joint equations (2)–(4) of :class:`~identification.dynamics.DynamicModel`.

Link equation (2), motor equation (3), their sum (4), the motor-side friction and the forward
dynamics of the elastic model. :class:`ElasticJointDynamics` is a mixin of
:class:`~identification.dynamics.DynamicModel`: its methods evaluate through the model's
``_call`` and ``_require`` and ask for the model's :meth:`mass_matrix` and
:meth:`drive_constants`; it is not meant to be used alone.
"""

from __future__ import annotations

import numpy as np


class ElasticJointDynamics:
    """Methods of :class:`~identification.dynamics.DynamicModel` for the elastic-joint model.

    Each method raises :class:`~filters.errors.ModelKindError` on a rigid model (except
    :meth:`total_torque`, which calls two that do) and
    :class:`~filters.errors.DimensionError` on states or parameters of the wrong shape.
    """

    def motor_friction(self, thetad, params=None, *, shared: bool = False) -> np.ndarray:
        """Motor-side friction τ_fm(θ̇) = F_vm θ̇ + F_sm sign(θ̇) of (3) (elastic model).

        Parameters
        ----------
        thetad : array_like
            (N, n) or (n,) motor velocities after the reduction (rad/s).
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's :attr:`base_values`.
        shared : bool
            As :meth:`inverse_dynamics`'s.

        Returns
        -------
        numpy.ndarray
            (N, n) or (n,) torques (N·m).
        """
        self._require(elastic=True, what="motor_friction")
        return self._call(
            "motor_friction", ("thetad",), (thetad,), params=params, shape=(self.n,),
            shared=shared,
        )  # fmt: skip

    def forward_dynamics_elastic(self, q, qd, theta, thetad, tau_m, tau_ext=None, params=None):
        """Link and motor accelerations (q̈, θ̈) of the elastic model (2)–(3).

        q̈ = M⁻¹ (τ_ext − C q̇ − G − τ_fa − K (q − θ)), θ̈ = J_mot⁻¹ (τ_m − τ_fm + K (q − θ)).

        Parameters
        ----------
        q, qd : array_like
            (N, n) or (n,) joint positions (rad) and velocities (rad/s).
        theta, thetad : array_like
            (N, n) or (n,) motor positions (rad) and velocities (rad/s) after the reduction.
        tau_m : array_like
            (N, n) or (n,) motor torques after the reduction (N·m).
        tau_ext : array_like, optional
            (N, n) or (n,) external joint torques (N·m); zero by default.
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's :attr:`base_values`.

        Returns
        -------
        qdd : numpy.ndarray
            (N, n) or (n,) joint accelerations (rad/s²).
        thetadd : numpy.ndarray
            (N, n) or (n,) motor accelerations (rad/s²).
        """
        self._require(elastic=True, what="forward_dynamics_elastic")
        zeros = np.zeros_like(np.asarray(qd, dtype=float))
        tau_ext = zeros if tau_ext is None else np.asarray(tau_ext, dtype=float)
        link_bias = self.link_torque(q, qd, zeros, theta, params)
        motor_bias = self.motor_torque(q, theta, thetad, zeros, params)
        inertia, _ = self.drive_constants(params)
        qdd = np.linalg.solve(self.mass_matrix(q, params), (tau_ext - link_bias)[..., None])[..., 0]
        return qdd, (np.asarray(tau_m, dtype=float) - motor_bias) / inertia

    def link_torque(self, q, qd, qdd, theta, params=None) -> np.ndarray:
        """Left-hand side of the link equation (2): M q̈ + C q̇ + G + τ_fa + K (q − θ) (= τ_ext).

        Parameters
        ----------
        q, qd, qdd : array_like
            (N, n) or (n,) joint positions (rad), velocities (rad/s), accelerations (rad/s²).
        theta : array_like
            (N, n) or (n,) motor positions after the reduction (rad).
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's :attr:`base_values`.

        Returns
        -------
        numpy.ndarray
            (N, n) or (n,) torques (N·m).
        """
        self._require(elastic=True, what="link_torque")
        return self._call(
            "link_torque",
            ("q", "qd", "qdd", "theta"),
            (q, qd, qdd, theta),
            params=params,
            shape=(self.n,),
        )

    def motor_torque(self, q, theta, thetad, thetadd, params=None) -> np.ndarray:
        """Left-hand side of the motor equation (3): J_mot θ̈ + τ_fm − K (q − θ) (= τ_m).

        Parameters
        ----------
        q : array_like
            (N, n) or (n,) joint positions (rad).
        theta, thetad, thetadd : array_like
            (N, n) or (n,) motor positions (rad), velocities (rad/s), accelerations (rad/s²)
            after the reduction.
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's :attr:`base_values`.

        Returns
        -------
        numpy.ndarray
            (N, n) or (n,) torques (N·m).
        """
        self._require(elastic=True, what="motor_torque")
        return self._call(
            "motor_torque",
            ("q", "theta", "thetad", "thetadd"),
            (q, theta, thetad, thetadd),
            params=params,
            shape=(self.n,),
        )

    def total_torque(self, q, qd, qdd, theta, thetad, thetadd, params=None) -> np.ndarray:
        """Left-hand side of the summed equation (4) (= τ_m + τ_ext): (2) plus (3).

        Parameters
        ----------
        q, qd, qdd : array_like
            (N, n) or (n,) joint positions (rad), velocities (rad/s), accelerations (rad/s²).
        theta, thetad, thetadd : array_like
            (N, n) or (n,) motor positions (rad), velocities (rad/s), accelerations (rad/s²)
            after the reduction.
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's :attr:`base_values`.

        Returns
        -------
        numpy.ndarray
            (N, n) or (n,) torques (N·m).
        """
        return self.link_torque(q, qd, qdd, theta, params) + self.motor_torque(
            q, theta, thetad, thetadd, params
        )
