"""Multi-DoF Dynamic Movement Primitives (Colome & Torras, Eqs. 1-5), fitted by least squares.

One public class, :class:`Dmp`, and the functions around it; the code lives in small private modules:

``_forcing_term``  the forcing term ``f(x) = Theta g(x) [+ Theta_e g_e(x)]`` of Eqs. 2 and 5 and its kernel
                   matrices on a time grid (:class:`ForcingTerm`)
``_response``      the exact first-order-hold response of the transformation system, Eq. 1 (:func:`integrate`),
                   and the per-grid responses that make a batch of rollouts one matrix product
``_fit``           the least squares of Eq. 3 (:func:`fit_weights`) and the demonstration on a uniform grid
``_files``         the model file, YAML or npz (``Dmp.save`` / ``Dmp.load``)
``_trajectory``    :func:`minimum_jerk` and the Savitzky-Golay :func:`differentiate`
``_dmp``           :class:`Dmp`, which ties them together

The canonical system and the kernels themselves are :mod:`dmp_learning.core.kernels`.
"""
from ._dmp import Dmp
from ._files import FORMAT_VERSION
from ._fit import fit_weights
from ._forcing_term import ForcingTerm
from ._response import ALPHA_Z, integrate
from ._trajectory import differentiate, minimum_jerk

__all__ = ["ALPHA_Z", "FORMAT_VERSION", "Dmp", "ForcingTerm", "differentiate", "fit_weights", "integrate",
           "minimum_jerk"]
