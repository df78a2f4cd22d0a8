"""Detecting the lost actuator from a motion residual, instead of being told its time.

:class:`~closedchain.control.actuator_loss.FailoverController` switches at the *declared*
failure time. :class:`DetectingFailoverController` is not told: it finds the failure from
what it commanded against what it measures, identifies the joint and the mode, and only then
switches to the same reduced output set
(:func:`~closedchain.control.actuator_loss.select_internal`).

The residual. The torque state is the dynamic extension's integrator of u, so the
controller knows the torque it *commanded*: ``tau_c[k+1] = clip(tau_c[k] + h u[k])`` (its
own integrator, saturated at the plant's torque limit as the plant's is). It does not read
the torque state of x (a measured torque would show the failure at once; a lost motor is
not seen in the command). With the measured q, q_dot and tau_c, the controller's own
normal coordinates z = T(x) (eq. (17)) give each third-order output's y' (a function of
q, q_dot) and the y'' the model predicts for the commanded torque; the measured y'' is the
difference of y' over the period. The residual

    r[k] = (y'[k] - y'[k-1]) / h - (y''_model[k] + y''_model[k-1]) / 2      (n_third,)

is zero for the exact model up to the trapezoid's O(h^2) (y'' is nearly linear in t over a
period: tau ramps at the held u). A torque error d = tau_actual - tau_c enters it as
``r = A d`` with A = Phi's third-order rows (Phi = d(y''')/du = d(y'')/d(tau): the same
matrix the law inverts, nothing derived again).

The observer (rate noise). r[k] differences the measured y' over one period, so rate noise
of sigma enters it as sigma / h (1e-4 rad/s peaks at 7.7 N m). The detector uses instead
the generalized-momentum observer of De Luca & Mattone (ICRA 2003; Haddadin, De Luca &
Albu-Schaeffer, IEEE T-RO 33(6), 2017: the momentum observer) written in the output coordinates, where
the "momentum" is y' itself and the model's y'' for the commanded torque is its modelled
rate: ``rho = K (y' - y'(0) - integral(y''_model + rho) dt)``, i.e. ``rho' = K (y''_meas -
y''_model - rho)``: rho follows r through the lag 1 / (1 + s/K) and never differentiates
q_dot (no acceleration; the noise enters as K sigma). Sampled exactly for r held over each
period: ``rho[k] = rho[k-1] + alpha (r[k] - rho[k-1])``, alpha = 1 - exp(-h K)
(:meth:`ResidualDetection.gain`; K = 1 / time_constant, no filter at 0). Everything in it
is the controller's own z and Phi: no equation is retyped.

Why a per-joint torque residual isolates the joint, and why it needs the single-fault
hypothesis. The chain has more actuators (n_q) than motion outputs: A is n_third x n_q
and its null space is the internal squeeze, which moves nothing. The motion alone cannot
tell every torque error apart; it can tell *one* joint's error apart, because the columns
A_j are pairwise independent (each joint pushes the outputs in its own direction). Under
"joint j alone failed", d_j = A_j . r / |A_j|^2 (N m) and the misfit |r - A_j d_j|; the
identified joint is the one whose column fits (the failed joint's misfit is 0.1 % on the
paper's circle, the others' 23-52 %).

Robust to the model's own mass error. A nominal-versus-plant mass error gives a residual
too, of the size of the failure's (32 N m at +/-50 % on the paper's circle, the lost
joint's torque 45 N m). But it varies slowly (it is the gravity and inertia of a wrong
mass along the path), the failure is a jump: the detector uses the observer residual's change over
``window`` samples, ``r[k] - r[k - window]``, which removes the slowly varying part. Its
size in torque is the smallest torque error that explains it (least squares, N m). An
alarm is ``consecutive`` samples over ``threshold``, from ``armed_after`` s (the start's
transient is itself a fast change of a mass error's residual).

Onset and mode (:mod:`closedchain.control._failure_fit`): after the alarm the lagged
residual holds only part of a jump, so the mode is not read from its size. Each hypothesis "joint j failed at
sample s, zero or stuck" predicts the residual's change over the last LOOK_BACK windows
from the detector's own commanded torques (the dead joint's error is -tau_c or tau_c(s) -
tau_c, through the observer's lag), up to a scale (a mass error scales the plant's
response) and a linear drift (a mass error's residual); the best fit gives the onset,
the mode, and for "stuck" the held torque tau_c(s) that the law then uses for the dead
joint (its commanded rate is zero from then on).

The names below are this package's; they are defined in its private modules (``_records``:
the detector's settings, records and residual; ``_controller``: the controller), which are
not part of the API.
"""

from __future__ import annotations

from ._controller import LOOK_BACK, DetectingFailoverController
from ._records import DetectedFailure, DetectionMemory, ResidualDetection, motion_residual, single_joint_fit

__all__ = [
    "DetectedFailure",
    "DetectingFailoverController",
    "DetectionMemory",
    "ResidualDetection",
    "motion_residual",
    "single_joint_fit",
    "LOOK_BACK",
]
